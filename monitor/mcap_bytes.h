// Little-endian serialization primitives of the MCAP format (internal to the
// writer and the reader).
#pragma once

#include <cstdint>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>

namespace direx::monitor::mcap {

// Appends MCAP primitives to a byte string.
class ByteAppender {
 public:
  explicit ByteAppender(std::string* out) : out_(out) {}

  void U8(std::uint8_t v) { out_->push_back(static_cast<char>(v)); }
  void U16(std::uint16_t v) { Le(v, 2); }
  void U32(std::uint32_t v) { Le(v, 4); }
  void U64(std::uint64_t v) { Le(v, 8); }
  void Raw(const void* data, std::size_t size) {
    out_->append(static_cast<const char*>(data), size);
  }
  // uint32 length-prefixed.
  void String(std::string_view s) {
    U32(static_cast<std::uint32_t>(s.size()));
    Raw(s.data(), s.size());
  }
  void StringMap(const std::map<std::string, std::string>& m) {
    std::uint32_t bytes = 0;
    for (const auto& [k, v] : m) bytes += 8 + static_cast<std::uint32_t>(k.size() + v.size());
    U32(bytes);
    for (const auto& [k, v] : m) {
      String(k);
      String(v);
    }
  }
  void U16U64Map(const std::map<std::uint16_t, std::uint64_t>& m) {
    U32(static_cast<std::uint32_t>(m.size() * 10));
    for (const auto& [k, v] : m) {
      U16(k);
      U64(v);
    }
  }
  // Opens a record: writes the opcode and a length placeholder; returns the
  // position to pass to EndRecord.
  std::size_t BeginRecord(std::uint8_t opcode) {
    U8(opcode);
    const std::size_t at = out_->size();
    U64(0);
    return at;
  }
  void EndRecord(std::size_t length_at) {
    const std::uint64_t length = out_->size() - length_at - 8;
    for (int i = 0; i < 8; ++i) {
      (*out_)[length_at + static_cast<std::size_t>(i)] =
          static_cast<char>((length >> (8 * i)) & 0xFF);
    }
  }

 private:
  void Le(std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out_->push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  }
  std::string* out_;
};

// Reads MCAP primitives from a byte range; every read is bounds-checked and a
// short read throws std::runtime_error naming the field and the record.
class ByteCursor {
 public:
  ByteCursor(std::string_view bytes, const char* record) : bytes_(bytes), record_(record) {}

  std::uint8_t U8(const char* field) { return static_cast<std::uint8_t>(Le(1, field)); }
  std::uint16_t U16(const char* field) { return static_cast<std::uint16_t>(Le(2, field)); }
  std::uint32_t U32(const char* field) { return static_cast<std::uint32_t>(Le(4, field)); }
  std::uint64_t U64(const char* field) { return Le(8, field); }
  std::string_view Bytes(std::size_t n, const char* field) {
    Need(n, field);
    std::string_view out = bytes_.substr(pos_, n);
    pos_ += n;
    return out;
  }
  std::string_view String(const char* field) { return Bytes(U32(field), field); }
  std::map<std::string, std::string> StringMap(const char* field) {
    std::map<std::string, std::string> out;
    ByteCursor inner(Bytes(U32(field), field), record_);
    while (!inner.AtEnd()) {
      std::string k(inner.String(field));
      out[k] = std::string(inner.String(field));
    }
    return out;
  }
  std::map<std::uint16_t, std::uint64_t> U16U64Map(const char* field) {
    std::map<std::uint16_t, std::uint64_t> out;
    ByteCursor inner(Bytes(U32(field), field), record_);
    while (!inner.AtEnd()) {
      const std::uint16_t k = inner.U16(field);
      out[k] = inner.U64(field);
    }
    return out;
  }
  std::string_view Rest() { return Bytes(bytes_.size() - pos_, "rest"); }
  bool AtEnd() const { return pos_ == bytes_.size(); }
  std::size_t position() const { return pos_; }

 private:
  void Need(std::size_t n, const char* field) const {
    if (bytes_.size() - pos_ < n) {
      throw std::runtime_error(std::string("MCAP ") + record_ + " record too short for field '" +
                               field + "'");
    }
  }
  std::uint64_t Le(int n, const char* field) {
    Need(static_cast<std::size_t>(n), field);
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) {
      v |= static_cast<std::uint64_t>(
               static_cast<unsigned char>(bytes_[pos_ + static_cast<std::size_t>(i)]))
           << (8 * i);
    }
    pos_ += static_cast<std::size_t>(n);
    return v;
  }
  std::string_view bytes_;
  const char* record_;
  std::size_t pos_ = 0;
};

}  // namespace direx::monitor::mcap
