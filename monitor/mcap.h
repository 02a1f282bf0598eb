// MCAP records shared by the writer and the reader.
//
// Written from the public MCAP format specification (format version 0, the
// magic "\x89MCAP0\r\n"): every record is <opcode:u8><length:u64><content>,
// integers little-endian, strings and byte arrays length-prefixed. Only the
// records direx writes are modelled; a reader skips the others.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>

namespace direx::monitor::mcap {

// The 8 bytes that open and close every MCAP file.
inline constexpr char kMagic[8] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr std::size_t kMagicSize = sizeof(kMagic);
// Opcode (1) + content length (8).
inline constexpr std::size_t kRecordPrefixSize = 9;
// Footer content: summary_start (8), summary_offset_start (8), summary_crc (4).
inline constexpr std::size_t kFooterContentSize = 20;

// Record opcodes of the specification.
enum class Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// A human-readable opcode name for error messages ("Chunk", "0x85" ...).
std::string OpcodeName(std::uint8_t opcode);

// The CRC32 of the specification (ISO-HDLC, as zlib computes it). Pass the
// previous value to continue a running checksum; start from 0.
std::uint32_t Crc32(std::uint32_t crc, const void* data, std::size_t size);

struct Header {
  std::string profile;
  std::string library;
};

struct Schema {
  std::uint16_t id = 0;
  std::string name;      // for protobuf: the message's full name
  std::string encoding;  // "protobuf"
  std::string data;      // for protobuf: a serialized FileDescriptorSet
};

struct Channel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;
  std::string topic;
  std::string message_encoding;  // "protobuf"
  std::map<std::string, std::string> metadata;
};

// A message as the reader hands it out: `data` points into the reader's
// buffer and is valid only during the callback that receives it.
struct MessageView {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0;      // ns
  std::uint64_t publish_time = 0;  // ns
  std::string_view data;
};

struct Statistics {
  std::uint64_t message_count = 0;
  std::uint16_t schema_count = 0;
  std::uint32_t channel_count = 0;
  std::uint32_t attachment_count = 0;
  std::uint32_t metadata_count = 0;
  std::uint32_t chunk_count = 0;
  std::uint64_t message_start_time = 0;
  std::uint64_t message_end_time = 0;
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

struct ChunkIndex {
  std::uint64_t message_start_time = 0;
  std::uint64_t message_end_time = 0;
  std::uint64_t chunk_start_offset = 0;
  std::uint64_t chunk_length = 0;  // whole record, prefix included
  std::map<std::uint16_t, std::uint64_t> message_index_offsets;
  std::uint64_t message_index_length = 0;
  std::string compression;
  std::uint64_t compressed_size = 0;
  std::uint64_t uncompressed_size = 0;
};

struct SummaryOffset {
  std::uint8_t group_opcode = 0;
  std::uint64_t group_start = 0;
  std::uint64_t group_length = 0;
};

struct Footer {
  std::uint64_t summary_start = 0;
  std::uint64_t summary_offset_start = 0;
  std::uint32_t summary_crc = 0;
};

}  // namespace direx::monitor::mcap
