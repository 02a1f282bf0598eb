#include "monitor/mcap_writer.h"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cassert>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "monitor/mcap_bytes.h"

namespace direx::monitor::mcap {

std::uint32_t Crc32(std::uint32_t crc, const void* data, std::size_t size) {
  // zlib takes uInt lengths: feed large buffers in pieces.
  const auto* p = static_cast<const Bytef*>(data);
  uLong c = crc;
  while (size > 0) {
    const uInt n = size > (1u << 30) ? (1u << 30) : static_cast<uInt>(size);
    c = crc32(c, p, n);
    p += n;
    size -= n;
  }
  return static_cast<std::uint32_t>(c);
}

std::string OpcodeName(std::uint8_t opcode) {
  switch (static_cast<Opcode>(opcode)) {
    case Opcode::kHeader:
      return "Header";
    case Opcode::kFooter:
      return "Footer";
    case Opcode::kSchema:
      return "Schema";
    case Opcode::kChannel:
      return "Channel";
    case Opcode::kMessage:
      return "Message";
    case Opcode::kChunk:
      return "Chunk";
    case Opcode::kMessageIndex:
      return "MessageIndex";
    case Opcode::kChunkIndex:
      return "ChunkIndex";
    case Opcode::kAttachment:
      return "Attachment";
    case Opcode::kAttachmentIndex:
      return "AttachmentIndex";
    case Opcode::kStatistics:
      return "Statistics";
    case Opcode::kMetadata:
      return "Metadata";
    case Opcode::kMetadataIndex:
      return "MetadataIndex";
    case Opcode::kSummaryOffset:
      return "SummaryOffset";
    case Opcode::kDataEnd:
      return "DataEnd";
  }
  char buf[8];
  std::snprintf(buf, sizeof(buf), "0x%02X", opcode);
  return buf;
}

namespace {

constexpr auto U8(Opcode op) { return static_cast<std::uint8_t>(op); }

void AppendSchema(std::string* out, const Schema& s) {
  ByteAppender a(out);
  const auto at = a.BeginRecord(U8(Opcode::kSchema));
  a.U16(s.id);
  a.String(s.name);
  a.String(s.encoding);
  a.String(s.data);  // uint32 length-prefixed bytes
  a.EndRecord(at);
}

void AppendChannel(std::string* out, const Channel& c) {
  ByteAppender a(out);
  const auto at = a.BeginRecord(U8(Opcode::kChannel));
  a.U16(c.id);
  a.U16(c.schema_id);
  a.String(c.topic);
  a.String(c.message_encoding);
  a.StringMap(c.metadata);
  a.EndRecord(at);
}

}  // namespace

Writer::Writer(const std::string& path, WriterOptions options)
    : path_(path), options_(std::move(options)) {
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr) {
    throw std::runtime_error("cannot create MCAP file '" + path + "': " + std::strerror(errno));
  }
  // Unbuffered: a record that Put() returned from is in the kernel, so that
  // Abandon() can cut the file at the end of the last one. With a stdio
  // buffer, records counted complete could still be in it when the disk
  // filled, and the cut left a chunk of zeros (a CRC mismatch). Records are
  // put whole (a chunk is two writes), so this costs a few calls per chunk.
  std::setvbuf(file_, nullptr, _IONBF, 0);
  chunk_records_.reserve(options_.chunk_size + (64 << 10));
  Put(kMagic, kMagicSize);
  scratch_.clear();
  ByteAppender a(&scratch_);
  const auto at = a.BeginRecord(U8(Opcode::kHeader));
  a.String(options_.profile);
  a.String(options_.library);
  a.EndRecord(at);
  Put(scratch_);
  committed_ = offset_;
}

Writer::~Writer() {
  if (file_ == nullptr) return;
  try {
    Close();
  } catch (const std::exception&) {
    // A destructor must not throw; the data section written so far stays readable.
  }
  if (file_ != nullptr) {
    std::fclose(file_);
    file_ = nullptr;
  }
  CloseIndexFile();
}

void Writer::CheckOpen(const char* what) const {
  if (file_ == nullptr)
    throw std::logic_error(std::string("MCAP writer: ") + what + " after Close()");
}

void Writer::Put(const void* data, std::size_t size) {
  if (size == 0) return;
  if (std::fwrite(data, 1, size, file_) != size) {
    throw std::runtime_error("cannot write MCAP file '" + path_ + "': " + std::strerror(errno));
  }
  data_crc_ = Crc32(data_crc_, data, size);
  offset_ += size;
}

std::uint16_t Writer::AddSchema(std::string_view name, std::string_view encoding,
                                std::string_view data) {
  CheckOpen("AddSchema");
  for (const Schema& s : schemas_) {
    if (s.name == name && s.encoding == encoding && s.data == data) return s.id;
  }
  if (schemas_.size() >= 0xFFFF) throw std::runtime_error("MCAP writer: more than 65535 schemas");
  Schema s;
  s.id = static_cast<std::uint16_t>(schemas_.size() + 1);
  s.name = name;
  s.encoding = encoding;
  s.data = data;
  scratch_.clear();
  AppendSchema(&scratch_, s);
  Put(scratch_);
  committed_ = offset_;
  schemas_.push_back(std::move(s));
  return schemas_.back().id;
}

std::uint16_t Writer::AddChannel(std::uint16_t schema_id, std::string_view topic,
                                 std::string_view message_encoding,
                                 const std::map<std::string, std::string>& metadata) {
  CheckOpen("AddChannel");
  if (schema_id > schemas_.size()) {
    throw std::invalid_argument("MCAP writer: channel '" + std::string(topic) +
                                "' names unknown schema_id " + std::to_string(schema_id));
  }
  if (channels_.size() >= 0xFFFF) throw std::runtime_error("MCAP writer: more than 65535 channels");
  Channel c;
  c.id = static_cast<std::uint16_t>(channels_.size() + 1);
  c.schema_id = schema_id;
  c.topic = topic;
  c.message_encoding = message_encoding;
  c.metadata = metadata;
  scratch_.clear();
  AppendChannel(&scratch_, c);
  Put(scratch_);
  committed_ = offset_;
  channels_.push_back(std::move(c));
  chunk_message_index_.emplace_back();
  return channels_.back().id;
}

void Writer::Write(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time,
                   std::uint64_t publish_time, const void* data, std::size_t size) {
  CheckOpen("Write");
  if (channel_id == 0 || channel_id > channels_.size()) {
    throw std::invalid_argument("MCAP writer: message on unknown channel_id " +
                                std::to_string(channel_id));
  }
  // Message index offsets are relative to the start of the chunk's records.
  chunk_message_index_[channel_id - 1].emplace_back(log_time, chunk_records_.size());
  ByteAppender a(&chunk_records_);
  a.U8(U8(Opcode::kMessage));
  a.U64(2 + 4 + 8 + 8 + size);
  a.U16(channel_id);
  a.U32(sequence);
  a.U64(log_time);
  a.U64(publish_time);
  a.Raw(data, size);

  if (chunk_messages_ == 0 || log_time < chunk_start_time_) chunk_start_time_ = log_time;
  if (chunk_messages_ == 0 || log_time > chunk_end_time_) chunk_end_time_ = log_time;
  ++chunk_messages_;
  if (statistics_.message_count == 0 || log_time < statistics_.message_start_time) {
    statistics_.message_start_time = log_time;
  }
  if (statistics_.message_count == 0 || log_time > statistics_.message_end_time) {
    statistics_.message_end_time = log_time;
  }
  ++statistics_.message_count;
  ++statistics_.channel_message_counts[channel_id];

  if (chunk_records_.size() >= options_.chunk_size) CloseChunk();
}

void Writer::CloseChunk() {
  if (chunk_messages_ == 0) return;
  const std::uint64_t chunk_start = offset_;

  // Chunk record: fields, then the records themselves (written without copying).
  scratch_.clear();
  ByteAppender a(&scratch_);
  a.U8(U8(Opcode::kChunk));
  a.U64(8 + 8 + 8 + 4 + 4 + 8 + chunk_records_.size());
  a.U64(chunk_start_time_);
  a.U64(chunk_end_time_);
  a.U64(chunk_records_.size());
  a.U32(Crc32(0, chunk_records_.data(), chunk_records_.size()));
  a.String("");  // no compression
  a.U64(chunk_records_.size());
  Put(scratch_);
  Put(chunk_records_);
  const std::uint64_t chunk_length = offset_ - chunk_start;

  // One message index per channel with messages in this chunk, by channel id
  // (the order of ChunkIndex.message_index_offsets).
  const std::uint64_t indexes_start = offset_;
  index_offsets_.clear();
  ByteAppender offsets(&index_offsets_);
  for (std::size_t i = 0; i < chunk_message_index_.size(); ++i) {
    auto& entries = chunk_message_index_[i];
    if (entries.empty()) continue;
    const auto channel_id = static_cast<std::uint16_t>(i + 1);
    offsets.U16(channel_id);
    offsets.U64(offset_);
    scratch_.clear();
    ByteAppender m(&scratch_);
    const auto at = m.BeginRecord(U8(Opcode::kMessageIndex));
    m.U16(channel_id);
    m.U32(static_cast<std::uint32_t>(entries.size() * 16));
    for (const auto& [log_time, record_offset] : entries) {
      m.U64(log_time);
      m.U64(record_offset);
    }
    m.EndRecord(at);
    Put(scratch_);
    entries.clear();
  }
  const std::uint64_t indexes_length = offset_ - indexes_start;
  committed_ = offset_;

  // Its ChunkIndex record for the summary, serialized at once.
  {
    ByteAppender c(&index_records_);
    const auto at = c.BeginRecord(U8(Opcode::kChunkIndex));
    c.U64(chunk_start_time_);
    c.U64(chunk_end_time_);
    c.U64(chunk_start);
    c.U64(chunk_length);
    c.U32(static_cast<std::uint32_t>(index_offsets_.size()));
    c.Raw(index_offsets_.data(), index_offsets_.size());
    c.U64(indexes_length);
    c.String("");                  // compression
    c.U64(chunk_records_.size());  // compressed size
    c.U64(chunk_records_.size());  // uncompressed size
    c.EndRecord(at);
  }
  ++statistics_.chunk_count;
  chunk_records_.clear();
  chunk_messages_ = 0;
  if (index_records_.size() >= options_.index_memory) SpillIndex();
}

void Writer::SpillIndex() {
  if (index_records_.empty()) return;
  if (index_fd_ < 0) {
    // Beside the recording, hidden, and unlinked at once: only this
    // descriptor refers to it, so it goes with the process, however it ends.
    const std::filesystem::path target(path_);
    std::string name =
        (target.parent_path() / ("." + target.filename().string() + ".index-XXXXXX")).string();
    index_fd_ = mkostemp(name.data(), O_CLOEXEC);
    if (index_fd_ < 0) {
      throw std::runtime_error("cannot create the chunk index side file '" + name +
                               "' of MCAP file '" + path_ + "': " + std::strerror(errno));
    }
    ::unlink(name.c_str());
  }
  // At its end as counted: a write cut short by a full disk is written over.
  for (std::size_t done = 0; done < index_records_.size();) {
    const ssize_t n =
        ::pwrite(index_fd_, index_records_.data() + done, index_records_.size() - done,
                 static_cast<off_t>(index_spilled_ + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      throw std::runtime_error("cannot write the chunk index side file of MCAP file '" + path_ +
                               "': " + std::strerror(n < 0 ? errno : ENOSPC));
    }
    done += static_cast<std::size_t>(n);
  }
  index_spilled_ += index_records_.size();
  index_records_.clear();
}

void Writer::CloseIndexFile() {
  if (index_fd_ >= 0) ::close(index_fd_);
  index_fd_ = -1;
}

void Writer::Flush() {
  CheckOpen("Flush");
  CloseChunk();
  if (std::fflush(file_) != 0) {
    throw std::runtime_error("cannot flush MCAP file '" + path_ + "': " + std::strerror(errno));
  }
}

bool Writer::Abandon() {
  CloseIndexFile();
  if (file_ == nullptr) return true;
  std::FILE* f = file_;
  file_ = nullptr;
  std::fflush(f);  // may fail again; what it could not write is cut below
  const int fd = fileno(f);
  bool ok = ftruncate(fd, static_cast<off_t>(committed_)) == 0;
  // The data section ends at the last complete record; a footer without a
  // summary (offsets 0) tells readers to scan. The CRC 0 means "not computed".
  std::string tail;
  {
    ByteAppender a(&tail);
    const auto at = a.BeginRecord(U8(Opcode::kDataEnd));
    a.U32(0);
    a.EndRecord(at);
    a.U8(U8(Opcode::kFooter));
    a.U64(kFooterContentSize);
    a.U64(0);
    a.U64(0);
    a.U32(0);
    a.Raw(kMagic, kMagicSize);
  }
  ok = ok && pwrite(fd, tail.data(), tail.size(), static_cast<off_t>(committed_)) ==
                 static_cast<ssize_t>(tail.size());
  offset_ = committed_ + (ok ? tail.size() : 0);
  if (!ok && ftruncate(fd, static_cast<off_t>(committed_)) != 0) ok = false;
  std::fclose(f);
  return ok;
}

void Writer::Close() {
  if (file_ == nullptr) return;
  CloseChunk();

  // Data end carries the CRC of every byte before it.
  scratch_.clear();
  {
    ByteAppender a(&scratch_);
    const auto at = a.BeginRecord(U8(Opcode::kDataEnd));
    a.U32(data_crc_);
    a.EndRecord(at);
  }
  Put(scratch_);

  // Summary, grouped by opcode; each group gets a summary offset. It goes to
  // the file as it is made, with its CRC (summary, summary offsets and footer
  // up to the CRC field) kept running, so that its chunk indexes need no
  // memory.
  const std::uint64_t summary_start = offset_;
  std::uint32_t summary_crc = 0;
  auto emit = [&](const void* data, std::size_t size) {
    Put(data, size);
    summary_crc = Crc32(summary_crc, data, size);
  };
  std::vector<SummaryOffset> groups;
  auto group = [&](Opcode op, const std::string& bytes) {
    if (bytes.empty()) return;
    groups.push_back({U8(op), offset_, bytes.size()});
    emit(bytes.data(), bytes.size());
  };
  std::string bytes;
  for (const Schema& s : schemas_) AppendSchema(&bytes, s);
  group(Opcode::kSchema, bytes);
  bytes.clear();
  for (const Channel& c : channels_) AppendChannel(&bytes, c);
  group(Opcode::kChannel, bytes);
  bytes.clear();
  {
    statistics_.schema_count = static_cast<std::uint16_t>(schemas_.size());
    statistics_.channel_count = static_cast<std::uint32_t>(channels_.size());
    ByteAppender a(&bytes);
    const auto at = a.BeginRecord(U8(Opcode::kStatistics));
    a.U64(statistics_.message_count);
    a.U16(statistics_.schema_count);
    a.U32(statistics_.channel_count);
    a.U32(statistics_.attachment_count);
    a.U32(statistics_.metadata_count);
    a.U32(statistics_.chunk_count);
    a.U64(statistics_.message_start_time);
    a.U64(statistics_.message_end_time);
    a.U16U64Map(statistics_.channel_message_counts);
    a.EndRecord(at);
  }
  group(Opcode::kStatistics, bytes);

  // Chunk indexes: those of the side file, in blocks, then those held.
  if (index_spilled_ + index_records_.size() > 0) {
    groups.push_back({U8(Opcode::kChunkIndex), offset_, index_spilled_ + index_records_.size()});
    std::string block(std::min<std::uint64_t>(index_spilled_, 64 << 10), '\0');
    for (std::uint64_t at = 0; at < index_spilled_;) {
      const auto want =
          static_cast<std::size_t>(std::min<std::uint64_t>(block.size(), index_spilled_ - at));
      const ssize_t n = ::pread(index_fd_, block.data(), want, static_cast<off_t>(at));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        throw std::runtime_error("cannot read the chunk index side file of MCAP file '" + path_ +
                                 "': " + (n < 0 ? std::strerror(errno) : "it is short"));
      }
      emit(block.data(), static_cast<std::size_t>(n));
      at += static_cast<std::uint64_t>(n);
    }
    emit(index_records_.data(), index_records_.size());
  }
  CloseIndexFile();

  const std::uint64_t summary_offset_start = offset_;
  bytes.clear();
  for (const SummaryOffset& g : groups) {
    ByteAppender a(&bytes);
    const auto at = a.BeginRecord(U8(Opcode::kSummaryOffset));
    a.U8(g.group_opcode);
    a.U64(g.group_start);
    a.U64(g.group_length);
    a.EndRecord(at);
  }

  // Footer: its CRC covers the summary, the summary offsets and the footer
  // up to (excluding) the CRC field.
  {
    ByteAppender a(&bytes);
    a.U8(U8(Opcode::kFooter));
    a.U64(kFooterContentSize);
    a.U64(summary_start);
    a.U64(summary_offset_start);
  }
  emit(bytes.data(), bytes.size());
  bytes.clear();
  {
    ByteAppender a(&bytes);
    a.U32(summary_crc);
    a.Raw(kMagic, kMagicSize);
  }
  Put(bytes);

  std::FILE* f = file_;
  file_ = nullptr;
  if (std::fclose(f) != 0) {
    throw std::runtime_error("cannot close MCAP file '" + path_ + "': " + std::strerror(errno));
  }
}

}  // namespace direx::monitor::mcap
