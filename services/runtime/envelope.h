// The direx wire envelope (docs/runtime.md "Wire format"): the CDR encoding of
// `struct ProtoEnvelope { sequence<octet> pb; }`, i.e. 4 bytes of
// encapsulation (CDR little or big endian), a uint32 length, the protobuf
// bytes, and at most 3 bytes of CDR padding. Decoding never throws and never
// reads outside the given bytes; it is a fuzz target (tests/fuzz/).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace direx {

inline constexpr uint32_t kEnvelopeHeaderBytes = 8;  // encapsulation (4) + length (4)

// The protobuf bytes inside `data`, or false if `data` is not an envelope
// (too short, another encapsulation, a length past the end, or more than 3
// bytes after the sequence).
bool decode_envelope(const uint8_t* data, size_t size, std::string_view* body);

// Protobuf field 1 (robot_id, varint) from serialized message bytes, 0 if the
// bytes do not start with it; protobuf writes fields in number order, so if
// present it comes first. The key of every per-robot topic.
uint32_t robot_id_of_bytes(std::string_view bytes);

}  // namespace direx
