// An MCAP writer for protobuf channels, robust to being killed.
//
// Layout of a file it writes:
//   Magic Header (Schema | Channel | Chunk MessageIndex...)* DataEnd
//   Schema... Channel... Statistics ChunkIndex... SummaryOffset... Footer Magic
// Schemas and channels go to the data section outside chunks as soon as they
// are added; messages are batched in uncompressed chunks (with CRC) that are
// closed and handed to the operating system when full and on every Flush().
// After a kill -9, the file therefore holds every message written before the
// last Flush() as complete records, and Reader::Scan reads it back; a clean
// Close() adds the summary and footer so that indexed readers work too.
//
// Memory stays bounded however long the recording (issue 15, the soak): the
// summary needs one ChunkIndex record per chunk (~8,000 an hour for the soak's
// 4.7 GB), so the writer keeps them serialized, and beyond
// WriterOptions::index_memory bytes appends them to a side file beside the
// recording that Close() copies into the summary. The side file is unlinked
// as soon as it is created: nothing is left behind, even after a kill -9, and
// it is on the recording's file system (not /tmp, which may be memory).
//
// Not thread-safe: a recorder that writes from several threads serializes
// its calls.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "monitor/mcap.h"

namespace direx::monitor::mcap {

struct WriterOptions {
  std::string profile;  // Header.profile; empty = none
  std::string library = "direx-monitor";
  std::size_t chunk_size = 1 << 20;  // close a chunk when its records reach this size
  // Serialized chunk index records held in memory; more go to the side file.
  std::size_t index_memory = 64 << 10;
};

class Writer {
 public:
  // Creates (truncates) `path` and writes the magic and the header. Throws
  // std::runtime_error naming the path when the file cannot be created.
  Writer(const std::string& path, WriterOptions options = {});
  // Closes the file cleanly if Close() was not called; errors are swallowed.
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Adds a schema and returns its id (1, 2, ...). Adding the same name,
  // encoding and data again returns the existing id.
  std::uint16_t AddSchema(std::string_view name, std::string_view encoding, std::string_view data);
  // Adds a channel on a schema added before (0 = no schema) and returns its id.
  std::uint16_t AddChannel(std::uint16_t schema_id, std::string_view topic,
                           std::string_view message_encoding,
                           const std::map<std::string, std::string>& metadata = {});
  // Appends one message on a channel added before. Times are ns.
  void Write(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time,
             std::uint64_t publish_time, const void* data, std::size_t size);
  void Write(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time,
             std::uint64_t publish_time, std::string_view data) {
    Write(channel_id, sequence, log_time, publish_time, data.data(), data.size());
  }
  // Closes the open chunk and hands every byte written so far to the
  // operating system, so that it survives the death of this process.
  void Flush();
  // Flush, then the data end, summary, summary offsets, footer and magic.
  // Further calls are no-ops. Throws std::runtime_error on an I/O error.
  void Close();
  // After an I/O error (a full disk): cuts the file back to its last complete
  // record and ends it there with a data end and a footer without summary,
  // so that readers scan every message up to that point; closes the file.
  // Never throws; false if even the few end bytes could not be written (the
  // file then ends at the last complete record).
  bool Abandon();

  std::uint64_t message_count() const { return statistics_.message_count; }
  std::uint64_t chunk_count() const { return statistics_.chunk_count; }
  std::uint64_t bytes_written() const { return offset_; }
  // Bytes of chunk index records in memory (at most index_memory plus one
  // record) and in the side file.
  std::size_t index_bytes_in_memory() const { return index_records_.size(); }
  std::uint64_t index_bytes_spilled() const { return index_spilled_; }
  const std::string& path() const { return path_; }

 private:
  void Put(const void* data, std::size_t size);
  void Put(const std::string& bytes) { Put(bytes.data(), bytes.size()); }
  void CloseChunk();
  // Appends the held chunk index records to the side file (created on first use).
  void SpillIndex();
  void CloseIndexFile();
  void CheckOpen(const char* what) const;

  std::string path_;
  WriterOptions options_;
  std::FILE* file_ = nullptr;
  std::uint64_t offset_ = 0;     // bytes written to the file so far
  std::uint64_t committed_ = 0;  // end of the last complete record (in the kernel)
  std::uint32_t data_crc_ = 0;   // running CRC of the data section

  std::vector<Schema> schemas_;    // id = index + 1
  std::vector<Channel> channels_;  // id = index + 1
  Statistics statistics_;
  // The summary's ChunkIndex records: the first index_spilled_ bytes in the
  // (unlinked) side file, the rest in index_records_.
  std::string index_records_;
  int index_fd_ = -1;
  std::uint64_t index_spilled_ = 0;

  // The open chunk: its records, time range and per-channel message index
  // (log_time, offset in the records) reused from chunk to chunk.
  std::string chunk_records_;
  std::uint64_t chunk_start_time_ = 0;
  std::uint64_t chunk_end_time_ = 0;
  std::uint64_t chunk_messages_ = 0;
  std::vector<std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_message_index_;
  std::string scratch_;
  std::string index_offsets_;  // the open chunk's ChunkIndex.message_index_offsets
};

}  // namespace direx::monitor::mcap
