// libFuzzer target: the envelope and payload decoder, the path every sample a
// service or the recorder receives goes through (docs/runtime.md "Wire
// format", services/runtime/envelope.h, monitor/proto_schema.h).
//
// The first input byte picks the topic (one of the core topics) and whether
// the recorder's path is taken; the rest is the DDS payload as it arrives.
// Services: envelope → key → ParseFromArray into the generated type. Recorder:
// envelope → DynamicDecoder::ToJson from the schema the type announces.
#include <google/protobuf/stubs/logging.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "monitor/proto_schema.h"
#include "services/runtime/core_topics.h"
#include "services/runtime/envelope.h"

namespace {

struct Types {
  std::vector<direx::TopicSpec> topics = direx::core_topics();
  direx::monitor::DynamicDecoder decoder;
  Types() {
    for (const auto& t : topics) {
      const auto* d =
          google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(t.type);
      decoder.AddFileDescriptorSet(direx::monitor::FileDescriptorSetFor(d));
    }
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // Protobuf logs every string that is not UTF-8: silence, for speed.
  static const bool quiet = (google::protobuf::SetLogHandler(nullptr), true);
  (void)quiet;
  static Types* types = new Types();
  if (size < 1) return 0;
  const uint8_t selector = data[0];
  const auto& topic = types->topics[(selector & 0x7f) % types->topics.size()];
  std::string_view body;
  if (!direx::decode_envelope(data + 1, size - 1, &body)) return 0;
  const uint32_t key = direx::robot_id_of_bytes(body);
  (void)key;
  if ((selector & 0x80) == 0) {
    const auto* d =
        google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(topic.type);
    const google::protobuf::Message* prototype =
        google::protobuf::MessageFactory::generated_factory()->GetPrototype(d);
    std::unique_ptr<google::protobuf::Message> message(prototype->New());
    if (message->ParseFromArray(body.data(), static_cast<int>(body.size()))) {
      std::string again;
      message->SerializeToString(&again);
    }
  } else {
    const auto result = types->decoder.ToJson(topic.type, body);
    (void)result;
  }
  return 0;
}
