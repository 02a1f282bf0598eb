// An MCAP reader: sequential scan (works on truncated files) and indexed
// reading through the summary (needs a cleanly closed file).
//
// Compressed chunks are not supported (direx writes none); they are reported
// as an error naming the compression.
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "monitor/mcap.h"

namespace direx::monitor::mcap {

// What a sequential scan found.
struct ScanResult {
  std::uint64_t message_count = 0;
  // The data section ended with a data end record and the summary and footer
  // after it are valid.
  bool complete = false;
  // The file ends before the data end record, inside or after a record, as
  // after a kill -9 of the writer. The messages before are all delivered.
  bool truncated = false;
  // A CRC mismatch or a malformed record stopped the scan (not truncation).
  bool corrupt = false;
  // Why the scan stopped early; empty when `complete`.
  std::string stop_reason;
  // Offset just past the last complete record read.
  std::uint64_t last_complete_record_end = 0;
};

// The summary section of a cleanly closed file.
struct Summary {
  Footer footer;
  std::map<std::uint16_t, Schema> schemas;
  std::map<std::uint16_t, Channel> channels;
  std::optional<Statistics> statistics;
  std::vector<ChunkIndex> chunk_indexes;
  std::vector<SummaryOffset> summary_offsets;
};

class Reader {
 public:
  // Called once per message. `schema` is null for a channel without schema.
  using MessageCallback =
      std::function<void(const Channel& channel, const Schema* schema, const MessageView& message)>;

  // Opens `path` and checks the leading magic. Throws std::runtime_error
  // naming the path if it cannot be opened or is not an MCAP file.
  explicit Reader(const std::string& path);
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  // Reads the file from the start, record by record, and calls `on_message`
  // for every message in a complete record (a chunk counts once its CRC is
  // verified). Stops at the data end, at the first incomplete record, or at
  // the first corrupt one; never throws on bad file content (exceptions
  // thrown by `on_message` propagate).
  ScanResult Scan(const MessageCallback& on_message);

  // The summary of a cleanly closed file, or nullopt when the file has no
  // valid footer (e.g. it was truncated). Throws std::runtime_error if the
  // footer is there but the summary is malformed or its CRC does not match.
  std::optional<Summary> ReadSummary();

  // Reads every message through the chunk indexes of the summary, chunk by
  // chunk in order of their start time; returns the number of messages.
  // Throws std::runtime_error when the file has no summary or a chunk is bad.
  std::uint64_t ReadIndexed(const MessageCallback& on_message);

  // The header (valid after Scan() or ReadIndexed()).
  const Header& header() const { return header_; }
  // Schemas and channels seen by the last Scan() or ReadIndexed().
  const std::map<std::uint16_t, Schema>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, Channel>& channels() const { return channels_; }
  std::uint64_t file_size() const { return file_size_; }

 private:
  void ReadAt(std::uint64_t offset, std::size_t size, std::string* out);
  // Parses the records of a chunk (after its CRC check) and delivers messages.
  std::uint64_t ReadChunk(std::string_view content, const MessageCallback& on_message);
  // Handles a Schema/Channel/Message record; returns 1 for a delivered message.
  std::uint64_t HandleRecord(std::uint8_t opcode, std::string_view content,
                             const MessageCallback& on_message);

  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t file_size_ = 0;
  Header header_;
  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::string buffer_;
};

}  // namespace direx::monitor::mcap
