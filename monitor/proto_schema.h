// Protobuf schemas without generated code: the FileDescriptorSet of a message
// type (what an MCAP protobuf schema and the direx schema topic carry), and a
// decoder that turns payload bytes into JSON given only such sets.
#pragma once

#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor_database.h>
#include <google/protobuf/dynamic_message.h>
#include <google/protobuf/message.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace direx::monitor {

// The serialized FileDescriptorSet of the file that defines `descriptor` and
// of all its transitive imports, imports first (as `protoc --include_imports`
// writes it).
std::string FileDescriptorSetFor(const google::protobuf::Descriptor* descriptor);

// The schema of a topic's type for a tool that follows a run: the
// FileDescriptorSet of a type linked into this binary, else the one announced
// for it on `schema` (`announced`: type -> serialized set), else empty.
std::string SchemaOf(const std::string& type, const std::map<std::string, std::string>& announced);

// The result of decoding one payload.
struct DecodeResult {
  // The payload is a well-formed message of the type with no unknown fields.
  bool ok = false;
  // The message as one line of JSON (proto field names, default values
  // included); empty when the bytes are not parseable at all.
  std::string json;
  // Why the payload is bad, naming the type and the size; empty when `ok`.
  std::string error;
};

// Decodes protobuf payloads by type name from FileDescriptorSets. Not
// thread-safe. Messages are reused per type, so decoding allocates little
// after the first payload of a type.
class DynamicDecoder {
 public:
  DynamicDecoder();
  ~DynamicDecoder();
  DynamicDecoder(const DynamicDecoder&) = delete;
  DynamicDecoder& operator=(const DynamicDecoder&) = delete;

  // Adds the files of a serialized FileDescriptorSet. Files already known by
  // name are skipped. Adding new files invalidates descriptors and messages
  // returned before. Throws std::invalid_argument if the bytes are not a
  // FileDescriptorSet.
  void AddFileDescriptorSet(std::string_view serialized);
  // Reads a descriptor set file (e.g. direx.desc written by protoc).
  void AddFileDescriptorSetFile(const std::string& path);

  // The descriptor of a message type, or null if no added set defines it.
  const google::protobuf::Descriptor* Find(const std::string& type_name);
  // A reused message of `type_name` (Clear()ed), or null if unknown.
  google::protobuf::Message* Prototype(const std::string& type_name);

  // Parses `payload` as `type_name` and renders it as JSON. Never throws on
  // bad bytes: they are reported in the result.
  DecodeResult ToJson(const std::string& type_name, std::string_view payload);
  // Parses only; returns the reused message (valid until the next call for
  // the same type) or null with `error` set.
  const google::protobuf::Message* Parse(const std::string& type_name, std::string_view payload,
                                         std::string* error);

 private:
  google::protobuf::SimpleDescriptorDatabase database_;
  std::unique_ptr<google::protobuf::DescriptorPool> pool_;
  std::unique_ptr<google::protobuf::DynamicMessageFactory> factory_;
  std::map<std::string, std::unique_ptr<google::protobuf::Message>, std::less<>> messages_;
};

// A short description of raw bytes for error messages: size and the first
// bytes in hex ("7 bytes: ff 00 13 ...").
std::string DescribeBytes(std::string_view bytes, std::size_t max_shown = 16);

}  // namespace direx::monitor
