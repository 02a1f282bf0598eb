#include "monitor/proto_schema.h"

#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/util/json_util.h>

#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace direx::monitor {
namespace {

namespace pb = google::protobuf;

// Depth-first over imports, so that every file follows its dependencies.
void CollectFiles(const pb::FileDescriptor* file, std::set<std::string>* seen,
                  pb::FileDescriptorSet* out) {
  if (!seen->insert(file->name()).second) return;
  for (int i = 0; i < file->dependency_count(); ++i) CollectFiles(file->dependency(i), seen, out);
  file->CopyTo(out->add_file());
}

// True if the message or any message inside it carries fields that its type
// does not define: the sign of bytes of another type, or of garbage.
bool HasUnknownFields(const pb::Message& message) {
  const pb::Reflection* reflection = message.GetReflection();
  if (!reflection->GetUnknownFields(message).empty()) return true;
  std::vector<const pb::FieldDescriptor*> fields;
  reflection->ListFields(message, &fields);
  for (const pb::FieldDescriptor* field : fields) {
    if (field->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE) continue;
    if (field->is_repeated()) {
      for (int i = 0; i < reflection->FieldSize(message, field); ++i) {
        if (HasUnknownFields(reflection->GetRepeatedMessage(message, field, i))) return true;
      }
    } else if (HasUnknownFields(reflection->GetMessage(message, field))) {
      return true;
    }
  }
  return false;
}

}  // namespace

std::string FileDescriptorSetFor(const pb::Descriptor* descriptor) {
  pb::FileDescriptorSet set;
  std::set<std::string> seen;
  CollectFiles(descriptor->file(), &seen, &set);
  return set.SerializeAsString();
}

std::string SchemaOf(const std::string& type, const std::map<std::string, std::string>& announced) {
  if (const auto* d = pb::DescriptorPool::generated_pool()->FindMessageTypeByName(type)) {
    return FileDescriptorSetFor(d);
  }
  const auto it = announced.find(type);
  return it == announced.end() ? std::string() : it->second;
}

std::string DescribeBytes(std::string_view bytes, std::size_t max_shown) {
  std::string out = std::to_string(bytes.size()) + (bytes.size() == 1 ? " byte" : " bytes");
  if (bytes.empty()) return out;
  out += ":";
  char hex[4];
  for (std::size_t i = 0; i < bytes.size() && i < max_shown; ++i) {
    std::snprintf(hex, sizeof(hex), " %02x", static_cast<unsigned char>(bytes[i]));
    out += hex;
  }
  if (bytes.size() > max_shown) out += " ...";
  return out;
}

DynamicDecoder::DynamicDecoder()
    : pool_(std::make_unique<pb::DescriptorPool>(&database_)),
      factory_(std::make_unique<pb::DynamicMessageFactory>(pool_.get())) {}

DynamicDecoder::~DynamicDecoder() {
  // Messages before the factory that made them, the factory before the pool.
  messages_.clear();
  factory_.reset();
  pool_.reset();
}

void DynamicDecoder::AddFileDescriptorSet(std::string_view serialized) {
  pb::FileDescriptorSet set;
  if (!set.ParseFromArray(serialized.data(), static_cast<int>(serialized.size()))) {
    throw std::invalid_argument("schema data is not a FileDescriptorSet (" +
                                DescribeBytes(serialized) + ")");
  }
  bool added = false;
  for (const pb::FileDescriptorProto& file : set.file()) {
    pb::FileDescriptorProto known;
    if (database_.FindFileByName(file.name(), &known)) continue;
    if (!database_.Add(file)) {
      throw std::invalid_argument("file '" + file.name() + "' of a FileDescriptorSet conflicts");
    }
    added = true;
  }
  if (added) {
    // The pool remembers failed look-ups: start it afresh over the new files.
    messages_.clear();
    factory_.reset();
    pool_ = std::make_unique<pb::DescriptorPool>(&database_);
    factory_ = std::make_unique<pb::DynamicMessageFactory>(pool_.get());
  }
}

void DynamicDecoder::AddFileDescriptorSetFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("cannot read descriptor set file '" + path + "'");
  std::ostringstream bytes;
  bytes << in.rdbuf();
  try {
    AddFileDescriptorSet(bytes.str());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("descriptor set file '" + path + "': " + e.what());
  }
}

const pb::Descriptor* DynamicDecoder::Find(const std::string& type_name) {
  return pool_->FindMessageTypeByName(type_name);
}

pb::Message* DynamicDecoder::Prototype(const std::string& type_name) {
  auto it = messages_.find(type_name);
  if (it == messages_.end()) {
    const pb::Descriptor* descriptor = Find(type_name);
    if (descriptor == nullptr) return nullptr;
    it = messages_
             .emplace(type_name,
                      std::unique_ptr<pb::Message>(factory_->GetPrototype(descriptor)->New()))
             .first;
  }
  it->second->Clear();
  return it->second.get();
}

const pb::Message* DynamicDecoder::Parse(const std::string& type_name, std::string_view payload,
                                         std::string* error) {
  pb::Message* message = Prototype(type_name);
  if (message == nullptr) {
    *error = "unknown message type '" + type_name + "' (not in any schema received)";
    return nullptr;
  }
  if (!message->ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
    *error = "payload is not a valid " + type_name + " (" + DescribeBytes(payload) + ")";
    return nullptr;
  }
  error->clear();
  return message;
}

DecodeResult DynamicDecoder::ToJson(const std::string& type_name, std::string_view payload) {
  DecodeResult result;
  const pb::Message* message = Parse(type_name, payload, &result.error);
  if (message == nullptr) return result;
  pb::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  const auto status = pb::util::MessageToJsonString(*message, &result.json, options);
  if (!status.ok()) {
    result.json.clear();
    result.error = "cannot render " + type_name + " as JSON: " + std::string(status.message());
    return result;
  }
  if (HasUnknownFields(*message)) {
    result.error = "payload has fields unknown to " + type_name + " (" + DescribeBytes(payload) +
                   "): wrong type or garbage";
    return result;
  }
  result.ok = true;
  return result;
}

}  // namespace direx::monitor
