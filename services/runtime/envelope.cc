#include "services/runtime/envelope.h"

#include <cstring>

namespace direx {

bool decode_envelope(const uint8_t* data, size_t size, std::string_view* body) {
  if (size < kEnvelopeHeaderBytes || data[0] != 0x00 || (data[1] != 0x01 && data[1] != 0x00) ||
      data[2] != 0 || data[3] != 0) {
    return false;
  }
  uint32_t length = 0;
  std::memcpy(&length, data + 4, 4);
  if (data[1] == 0x00) length = __builtin_bswap32(length);  // CDR big endian
  const size_t room = size - kEnvelopeHeaderBytes;
  // CDR may pad to 4 bytes after the sequence.
  if (length > room || room - length >= 4) return false;
  *body = std::string_view(reinterpret_cast<const char*>(data + kEnvelopeHeaderBytes), length);
  return true;
}

uint32_t robot_id_of_bytes(std::string_view bytes) {
  if (bytes.empty() || static_cast<uint8_t>(bytes[0]) != 0x08) return 0;
  uint64_t value = 0;
  for (size_t i = 1, shift = 0; i < bytes.size() && shift < 64; ++i, shift += 7) {
    const auto byte = static_cast<uint8_t>(bytes[i]);
    value |= static_cast<uint64_t>(byte & 0x7f) << shift;
    if ((byte & 0x80) == 0) return static_cast<uint32_t>(value);
  }
  return 0;
}

}  // namespace direx
