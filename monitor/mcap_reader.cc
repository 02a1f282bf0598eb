#include "monitor/mcap_reader.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "monitor/mcap_bytes.h"

namespace direx::monitor::mcap {
namespace {

constexpr auto U8(Opcode op) { return static_cast<std::uint8_t>(op); }

std::uint64_t LeU64(const char* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i)
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}

Schema ParseSchema(std::string_view content) {
  ByteCursor c(content, "Schema");
  Schema s;
  s.id = c.U16("id");
  s.name = c.String("name");
  s.encoding = c.String("encoding");
  s.data = c.String("data");
  return s;
}

Channel ParseChannel(std::string_view content) {
  ByteCursor c(content, "Channel");
  Channel ch;
  ch.id = c.U16("id");
  ch.schema_id = c.U16("schema_id");
  ch.topic = c.String("topic");
  ch.message_encoding = c.String("message_encoding");
  ch.metadata = c.StringMap("metadata");
  return ch;
}

MessageView ParseMessage(std::string_view content) {
  ByteCursor c(content, "Message");
  MessageView m;
  m.channel_id = c.U16("channel_id");
  m.sequence = c.U32("sequence");
  m.log_time = c.U64("log_time");
  m.publish_time = c.U64("publish_time");
  m.data = c.Rest();
  return m;
}

Statistics ParseStatistics(std::string_view content) {
  ByteCursor c(content, "Statistics");
  Statistics s;
  s.message_count = c.U64("message_count");
  s.schema_count = c.U16("schema_count");
  s.channel_count = c.U32("channel_count");
  s.attachment_count = c.U32("attachment_count");
  s.metadata_count = c.U32("metadata_count");
  s.chunk_count = c.U32("chunk_count");
  s.message_start_time = c.U64("message_start_time");
  s.message_end_time = c.U64("message_end_time");
  s.channel_message_counts = c.U16U64Map("channel_message_counts");
  return s;
}

ChunkIndex ParseChunkIndex(std::string_view content) {
  ByteCursor c(content, "ChunkIndex");
  ChunkIndex i;
  i.message_start_time = c.U64("message_start_time");
  i.message_end_time = c.U64("message_end_time");
  i.chunk_start_offset = c.U64("chunk_start_offset");
  i.chunk_length = c.U64("chunk_length");
  i.message_index_offsets = c.U16U64Map("message_index_offsets");
  i.message_index_length = c.U64("message_index_length");
  i.compression = c.String("compression");
  i.compressed_size = c.U64("compressed_size");
  i.uncompressed_size = c.U64("uncompressed_size");
  return i;
}

// The records of a chunk, after checking compression and CRC.
std::string_view ChunkRecords(std::string_view content) {
  ByteCursor c(content, "Chunk");
  c.U64("message_start_time");
  c.U64("message_end_time");
  const std::uint64_t uncompressed_size = c.U64("uncompressed_size");
  const std::uint32_t crc = c.U32("uncompressed_crc");
  const std::string_view compression = c.String("compression");
  const std::uint64_t records_size = c.U64("records");
  const std::string_view records = c.Bytes(records_size, "records");
  if (!compression.empty()) {
    throw std::runtime_error("MCAP chunk compressed with '" + std::string(compression) +
                             "' is not supported");
  }
  if (uncompressed_size != records.size()) {
    throw std::runtime_error("MCAP chunk uncompressed_size " + std::to_string(uncompressed_size) +
                             " differs from its records size " + std::to_string(records.size()));
  }
  if (crc != 0 && Crc32(0, records.data(), records.size()) != crc) {
    throw std::runtime_error("MCAP chunk CRC mismatch");
  }
  return records;
}

}  // namespace

Reader::Reader(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (file_ == nullptr) {
    throw std::runtime_error("cannot open MCAP file '" + path + "': " + std::strerror(errno));
  }
  std::fseek(file_, 0, SEEK_END);
  file_size_ = static_cast<std::uint64_t>(std::ftell(file_));
  std::string magic;
  if (file_size_ < kMagicSize) {
    std::fclose(file_);
    throw std::runtime_error("'" + path + "' is not an MCAP file: shorter than the magic");
  }
  ReadAt(0, kMagicSize, &magic);
  if (std::memcmp(magic.data(), kMagic, kMagicSize) != 0) {
    std::fclose(file_);
    throw std::runtime_error("'" + path + "' is not an MCAP file: bad magic");
  }
}

Reader::~Reader() {
  if (file_ != nullptr) std::fclose(file_);
}

void Reader::ReadAt(std::uint64_t offset, std::size_t size, std::string* out) {
  // A length read from the file may be anything: check it against the file
  // before allocating (a header announcing 2^64 - 1 bytes threw
  // std::length_error out of ReadIndexed; tests/fuzz/regressions/mcap/).
  if (offset > file_size_ || size > file_size_ - offset) {
    throw std::runtime_error("cannot read " + std::to_string(size) + " bytes at offset " +
                             std::to_string(offset) + " of '" + path_ + "': the file has " +
                             std::to_string(file_size_) + " bytes");
  }
  out->resize(size);
  if (size == 0) return;
  if (std::fseek(file_, static_cast<long>(offset), SEEK_SET) != 0 ||
      std::fread(out->data(), 1, size, file_) != size) {
    throw std::runtime_error("cannot read " + std::to_string(size) + " bytes at offset " +
                             std::to_string(offset) + " of '" + path_ + "'");
  }
}

std::uint64_t Reader::HandleRecord(std::uint8_t opcode, std::string_view content,
                                   const MessageCallback& on_message) {
  switch (static_cast<Opcode>(opcode)) {
    case Opcode::kSchema: {
      Schema s = ParseSchema(content);
      if (s.id != 0) schemas_[s.id] = std::move(s);  // id 0 is invalid: ignored
      return 0;
    }
    case Opcode::kChannel: {
      Channel c = ParseChannel(content);
      channels_[c.id] = std::move(c);
      return 0;
    }
    case Opcode::kMessage: {
      const MessageView m = ParseMessage(content);
      const auto channel = channels_.find(m.channel_id);
      if (channel == channels_.end()) {
        throw std::runtime_error("MCAP message on channel " + std::to_string(m.channel_id) +
                                 " before its Channel record");
      }
      const auto schema = schemas_.find(channel->second.schema_id);
      on_message(channel->second, schema == schemas_.end() ? nullptr : &schema->second, m);
      return 1;
    }
    default:
      return 0;  // other records carry nothing a message reader needs
  }
}

std::uint64_t Reader::ReadChunk(std::string_view content, const MessageCallback& on_message) {
  const std::string_view records = ChunkRecords(content);
  // Check every inner record's framing before delivering any message, so a
  // chunk is delivered whole or not at all.
  for (std::size_t pos = 0; pos < records.size();) {
    if (records.size() - pos < kRecordPrefixSize)
      throw std::runtime_error("MCAP chunk ends inside a record prefix");
    const std::uint64_t length = LeU64(records.data() + pos + 1);
    if (length > records.size() - pos - kRecordPrefixSize) {
      throw std::runtime_error("MCAP chunk ends inside a record");
    }
    pos += kRecordPrefixSize + length;
  }
  std::uint64_t messages = 0;
  for (std::size_t pos = 0; pos < records.size();) {
    const auto opcode = static_cast<std::uint8_t>(records[pos]);
    const std::uint64_t length = LeU64(records.data() + pos + 1);
    messages += HandleRecord(opcode, records.substr(pos + kRecordPrefixSize, length), on_message);
    pos += kRecordPrefixSize + length;
  }
  return messages;
}

ScanResult Reader::Scan(const MessageCallback& on_message) {
  ScanResult result;
  schemas_.clear();
  channels_.clear();
  std::uint64_t pos = kMagicSize;
  std::uint32_t crc = Crc32(0, kMagic, kMagicSize);
  bool first = true;
  std::string prefix;
  while (true) {
    result.last_complete_record_end = pos;
    const std::uint64_t remaining = file_size_ - pos;
    if (remaining == 0) {
      result.truncated = true;
      result.stop_reason = "file ends after " + std::to_string(pos) +
                           " bytes without a data end record (writer did not close it)";
      return result;
    }
    if (remaining < kRecordPrefixSize) {
      result.truncated = true;
      result.stop_reason = "file ends inside a record prefix at offset " + std::to_string(pos);
      return result;
    }
    ReadAt(pos, kRecordPrefixSize, &prefix);
    const auto opcode = static_cast<std::uint8_t>(prefix[0]);
    const std::uint64_t length = LeU64(prefix.data() + 1);
    if (length > remaining - kRecordPrefixSize) {
      result.truncated = true;
      result.stop_reason = OpcodeName(opcode) + " record at offset " + std::to_string(pos) +
                           " is incomplete: " + std::to_string(length) + " bytes announced, " +
                           std::to_string(remaining - kRecordPrefixSize) + " present";
      return result;
    }
    ReadAt(pos + kRecordPrefixSize, static_cast<std::size_t>(length), &buffer_);
    const std::string_view content(buffer_);
    try {
      if (first && opcode != U8(Opcode::kHeader)) {
        throw std::runtime_error("first record is " + OpcodeName(opcode) + ", not Header");
      }
      if (opcode == U8(Opcode::kHeader)) {
        ByteCursor c(content, "Header");
        header_.profile = c.String("profile");
        header_.library = c.String("library");
      } else if (opcode == U8(Opcode::kDataEnd)) {
        ByteCursor c(content, "DataEnd");
        const std::uint32_t expected = c.U32("data_section_crc");
        if (expected != 0 && expected != crc) throw std::runtime_error("data section CRC mismatch");
        result.last_complete_record_end = pos + kRecordPrefixSize + length;
        if (const auto summary = ReadSummary()) {
          result.complete = true;
        } else {
          result.truncated = true;
          result.stop_reason = "data end present but the footer is missing or incomplete";
        }
        return result;
      } else if (opcode == U8(Opcode::kFooter)) {
        // A file without data end (allowed by the spec) ends with its footer.
        result.last_complete_record_end = pos + kRecordPrefixSize + length;
        result.complete = true;
        return result;
      } else if (opcode == U8(Opcode::kChunk)) {
        result.message_count += ReadChunk(content, on_message);
      } else {
        result.message_count += HandleRecord(opcode, content, on_message);
      }
    } catch (const std::runtime_error& e) {
      result.corrupt = true;
      result.stop_reason =
          OpcodeName(opcode) + " record at offset " + std::to_string(pos) + ": " + e.what();
      return result;
    }
    first = false;
    crc = Crc32(crc, prefix.data(), prefix.size());
    crc = Crc32(crc, buffer_.data(), buffer_.size());
    pos += kRecordPrefixSize + length;
  }
}

std::optional<Summary> Reader::ReadSummary() {
  constexpr std::uint64_t kFooterRecordSize = kRecordPrefixSize + kFooterContentSize;
  if (file_size_ < kMagicSize + kFooterRecordSize + kMagicSize) return std::nullopt;
  const std::uint64_t footer_at = file_size_ - kMagicSize - kFooterRecordSize;
  std::string tail;
  ReadAt(footer_at, kFooterRecordSize + kMagicSize, &tail);
  if (std::memcmp(tail.data() + kFooterRecordSize, kMagic, kMagicSize) != 0 ||
      static_cast<std::uint8_t>(tail[0]) != U8(Opcode::kFooter) ||
      LeU64(tail.data() + 1) != kFooterContentSize) {
    return std::nullopt;
  }
  Summary summary;
  ByteCursor f(std::string_view(tail).substr(kRecordPrefixSize, kFooterContentSize), "Footer");
  summary.footer.summary_start = f.U64("summary_start");
  summary.footer.summary_offset_start = f.U64("summary_offset_start");
  summary.footer.summary_crc = f.U32("summary_crc");
  const Footer& footer = summary.footer;
  if (footer.summary_start == 0) return summary;  // a file without summary section
  if (footer.summary_start > footer_at ||
      (footer.summary_offset_start != 0 && (footer.summary_offset_start < footer.summary_start ||
                                            footer.summary_offset_start > footer_at))) {
    throw std::runtime_error("MCAP footer of '" + path_ + "' points outside the file");
  }
  // The CRC covers the summary up to and including summary_offset_start.
  std::string bytes;
  ReadAt(footer.summary_start, static_cast<std::size_t>(footer_at - footer.summary_start), &bytes);
  if (footer.summary_crc != 0) {
    std::uint32_t crc = Crc32(0, bytes.data(), bytes.size());
    crc = Crc32(crc, tail.data(), kRecordPrefixSize + 16);
    if (crc != footer.summary_crc)
      throw std::runtime_error("MCAP summary CRC mismatch in '" + path_ + "'");
  }
  std::string_view records(bytes);
  for (std::size_t pos = 0; pos < records.size();) {
    if (records.size() - pos < kRecordPrefixSize)
      throw std::runtime_error("MCAP summary ends inside a record");
    const auto opcode = static_cast<std::uint8_t>(records[pos]);
    const std::uint64_t length = LeU64(records.data() + pos + 1);
    if (length > records.size() - pos - kRecordPrefixSize)
      throw std::runtime_error("MCAP summary record overruns the footer");
    const std::string_view content = records.substr(pos + kRecordPrefixSize, length);
    switch (static_cast<Opcode>(opcode)) {
      case Opcode::kSchema: {
        Schema s = ParseSchema(content);
        if (s.id != 0) summary.schemas[s.id] = std::move(s);
        break;
      }
      case Opcode::kChannel: {
        Channel c = ParseChannel(content);
        summary.channels[c.id] = std::move(c);
        break;
      }
      case Opcode::kStatistics:
        summary.statistics = ParseStatistics(content);
        break;
      case Opcode::kChunkIndex:
        summary.chunk_indexes.push_back(ParseChunkIndex(content));
        break;
      case Opcode::kSummaryOffset: {
        ByteCursor c(content, "SummaryOffset");
        SummaryOffset o;
        o.group_opcode = c.U8("group_opcode");
        o.group_start = c.U64("group_start");
        o.group_length = c.U64("group_length");
        summary.summary_offsets.push_back(o);
        break;
      }
      default:
        break;  // attachment/metadata indexes: not used by direx
    }
    pos += kRecordPrefixSize + length;
  }
  return summary;
}

std::uint64_t Reader::ReadIndexed(const MessageCallback& on_message) {
  std::optional<Summary> summary = ReadSummary();
  if (!summary) {
    throw std::runtime_error("'" + path_ + "' has no footer (not closed cleanly): use Scan()");
  }
  // Header for completeness.
  std::string prefix;
  ReadAt(kMagicSize, kRecordPrefixSize, &prefix);
  if (static_cast<std::uint8_t>(prefix[0]) == U8(Opcode::kHeader)) {
    ReadAt(kMagicSize + kRecordPrefixSize, static_cast<std::size_t>(LeU64(prefix.data() + 1)),
           &buffer_);
    ByteCursor c(buffer_, "Header");
    header_.profile = c.String("profile");
    header_.library = c.String("library");
  }
  schemas_ = summary->schemas;
  channels_ = summary->channels;
  std::vector<ChunkIndex> chunks = summary->chunk_indexes;
  std::stable_sort(chunks.begin(), chunks.end(), [](const ChunkIndex& a, const ChunkIndex& b) {
    return a.message_start_time < b.message_start_time;
  });
  std::uint64_t messages = 0;
  for (const ChunkIndex& chunk : chunks) {
    if (chunk.chunk_length < kRecordPrefixSize ||
        chunk.chunk_start_offset + chunk.chunk_length > file_size_) {
      throw std::runtime_error("MCAP chunk index points outside '" + path_ + "'");
    }
    ReadAt(chunk.chunk_start_offset, static_cast<std::size_t>(chunk.chunk_length), &buffer_);
    if (static_cast<std::uint8_t>(buffer_[0]) != U8(Opcode::kChunk) ||
        LeU64(buffer_.data() + 1) != chunk.chunk_length - kRecordPrefixSize) {
      throw std::runtime_error("MCAP chunk index at offset " +
                               std::to_string(chunk.chunk_start_offset) +
                               " does not point to a chunk");
    }
    messages += ReadChunk(std::string_view(buffer_).substr(kRecordPrefixSize), on_message);
  }
  return messages;
}

}  // namespace direx::monitor::mcap
