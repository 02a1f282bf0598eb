#include "monitor/proto_schema.h"

#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include <random>
#include <string>

#include "direx/idl/metric.pb.h"
#include "direx/idl/schema.pb.h"
#include "direx/idl/sensor.pb.h"

namespace direx::monitor {
namespace {

namespace pb = google::protobuf;

SensorSample MakeSample() {
  SensorSample s;
  s.set_robot_id(3);
  s.set_tick(1234567890123ULL);
  s.set_sim_time(12.5);
  s.add_values(0.25);
  s.add_values(-1.5);
  s.mutable_task()->mutable_position()->set_x(1.0);
  s.mutable_task()->mutable_position()->set_y(-2.0);
  s.set_publish_time_ns(42);
  return s;
}

TEST(FileDescriptorSetFor, ListsImportsBeforeTheirUsers) {
  pb::FileDescriptorSet set;
  ASSERT_TRUE(set.ParseFromString(FileDescriptorSetFor(SchemaAnnouncement::descriptor())));
  ASSERT_EQ(set.file_size(), 2);
  EXPECT_EQ(set.file(0).name(), "google/protobuf/descriptor.proto");
  EXPECT_EQ(set.file(1).name(), "schema.proto");

  ASSERT_TRUE(set.ParseFromString(FileDescriptorSetFor(SensorSample::descriptor())));
  ASSERT_EQ(set.file_size(), 2);
  EXPECT_EQ(set.file(0).name(), "common.proto");
  EXPECT_EQ(set.file(1).name(), "sensor.proto");
}

TEST(DynamicDecoder, DecodesWithoutGeneratedCode) {
  DynamicDecoder decoder;
  decoder.AddFileDescriptorSet(FileDescriptorSetFor(SensorSample::descriptor()));
  ASSERT_NE(decoder.Find("direx.SensorSample"), nullptr);
  // The decoder's descriptor comes from its own pool, not the generated one.
  EXPECT_NE(decoder.Find("direx.SensorSample"), SensorSample::descriptor());

  const SensorSample sample = MakeSample();
  const DecodeResult r = decoder.ToJson("direx.SensorSample", sample.SerializeAsString());
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.json.find('\n'), std::string::npos);  // one line per message
  EXPECT_NE(r.json.find("\"robot_id\":3"), std::string::npos) << r.json;
  EXPECT_NE(r.json.find("\"diverged\":false"), std::string::npos) << r.json;  // defaults shown

  // The JSON parses back into the generated type as the same message.
  SensorSample back;
  ASSERT_TRUE(pb::util::JsonStringToMessage(r.json, &back).ok()) << r.json;
  EXPECT_TRUE(pb::util::MessageDifferencer::Equals(back, sample)) << back.DebugString();
}

TEST(DynamicDecoder, DecodesMapsAndReadsDescriptorSetFiles) {
  DynamicDecoder decoder;
  decoder.AddFileDescriptorSet(FileDescriptorSetFor(Metric::descriptor()));
  // Adding the same files again is harmless.
  decoder.AddFileDescriptorSet(FileDescriptorSetFor(Metric::descriptor()));
  Metric m;
  m.set_name("nrmse");
  m.set_value(0.125);
  (*m.mutable_labels())["primitive"] = "3";
  const DecodeResult r = decoder.ToJson("direx.Metric", m.SerializeAsString());
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_NE(r.json.find("\"labels\":{\"primitive\":\"3\"}"), std::string::npos) << r.json;

  // The descriptor set that the build writes next to the binaries.
  DynamicDecoder from_file;
  from_file.AddFileDescriptorSetFile(DIREX_DESCRIPTOR_SET);
  EXPECT_NE(from_file.Find("direx.ControllerState"), nullptr);
  EXPECT_TRUE(from_file.ToJson("direx.SensorSample", MakeSample().SerializeAsString()).ok);
}

TEST(DynamicDecoder, ReportsGarbageAndUnknownTypes) {
  DynamicDecoder decoder;
  decoder.AddFileDescriptorSet(FileDescriptorSetFor(SensorSample::descriptor()));

  // Not parseable at all: a truncated varint.
  DecodeResult r = decoder.ToJson("direx.SensorSample", std::string("\x10\xff\xff", 3));
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.json.empty());
  EXPECT_NE(r.error.find("not a valid direx.SensorSample (3 bytes: 10 ff ff)"), std::string::npos)
      << r.error;

  // Parseable, but as fields that SensorSample does not have.
  r = decoder.ToJson("direx.SensorSample", std::string("\xa8\x1f\x01", 3));  // field 501 = 1
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("unknown to direx.SensorSample"), std::string::npos) << r.error;

  // Unknown fields nested inside a known sub-message are found too.
  SensorSample s = MakeSample();
  std::string nested = s.SerializeAsString();
  nested += std::string("\x2a\x03\xa8\x1f\x01", 5);  // task (5) { field 501 = 1 }
  r = decoder.ToJson("direx.SensorSample", nested);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("unknown to"), std::string::npos) << r.error;

  r = decoder.ToJson("direx.NoSuchType", "");
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("unknown message type 'direx.NoSuchType'"), std::string::npos);

  EXPECT_THROW(decoder.AddFileDescriptorSet("\xff\xff garbage"), std::invalid_argument);

  // Random bytes never crash the decoder; each is reported or decoded.
  std::mt19937 rng(7);
  int reported = 0;
  for (int i = 0; i < 2000; ++i) {
    std::string bytes(static_cast<std::size_t>(rng() % 64), '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xFF);
    const DecodeResult g = decoder.ToJson("direx.SensorSample", bytes);
    EXPECT_NE(g.ok, !g.error.empty());
    reported += g.ok ? 0 : 1;
  }
  EXPECT_GT(reported, 1900);  // random bytes are almost never a clean SensorSample
}

}  // namespace
}  // namespace direx::monitor
