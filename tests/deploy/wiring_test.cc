// The launcher's wiring check and start-barrier expectations.
#include "deploy/launcher/wiring.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace direx::launch {
namespace {

using ::testing::Contains;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

Endpoint Pub(const std::string& topic, const std::string& type = "direx.SensorSample") {
  return {topic, type, "stream", true, false, false};
}
Endpoint Sub(const std::string& topic, const std::string& type = "direx.SensorSample") {
  return {topic, type, "stream", false, false, false};
}

Placement P(const std::string& name, std::vector<Endpoint> endpoints) {
  Placement p;
  p.name = name;
  p.endpoints = std::move(endpoints);
  return p;
}

TEST(WiringTest, AcceptsAClosedLoop) {
  EXPECT_THAT(CheckWiring({P("sim", {Pub("sensors"), Sub("motors", "direx.MotorCommand")}),
                           P("controller", {Sub("sensors"), Pub("motors", "direx.MotorCommand")})}),
              IsEmpty());
}

TEST(WiringTest, RefusesASubscriptionNobodyPublishesNamingTopicTypeAndQos) {
  const auto errors =
      CheckWiring({P("sim", {Pub("sensors"), Sub("motors", "direx.MotorCommand")})});
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0], HasSubstr("sim subscribes to 'motors' (direx.MotorCommand, stream)"));
  EXPECT_THAT(errors[0], HasSubstr("no service of this run publishes"));
}

TEST(WiringTest, AnOptionalSubscriptionMayHaveNoPublisher) {
  Endpoint optional = Sub("models", "direx.Model");
  optional.optional = true;
  EXPECT_THAT(CheckWiring({P("recorder", {optional})}), IsEmpty());
}

TEST(WiringTest, RefusesTwoTypesOnOneTopic) {
  const auto errors =
      CheckWiring({P("a", {Pub("sensors")}), P("b", {Sub("sensors", "direx.Pose")})});
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0], HasSubstr("one topic carries one type"));
}

TEST(WiringTest, RefusesOwnershipKindsThatCannotMatch) {
  Endpoint exclusive = Pub("motors", "direx.MotorCommand");
  exclusive.exclusive_ownership = true;
  const auto errors =
      CheckWiring({P("ctl", {exclusive}), P("sim", {Sub("motors", "direx.MotorCommand")})});
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0], HasSubstr("ownership kinds cannot match"));
}

TEST(WiringTest, ExpectsEveryPeerAndNamesWhatIsMissing) {
  const std::vector<Placement> run = {P("sim", {Pub("sensors")}), P("controller", {Sub("sensors")}),
                                      P("recorder", {Sub("sensors")})};
  const auto expected = ExpectedMatches(run);
  ASSERT_EQ(expected.size(), 3u);
  EXPECT_EQ(expected[0].placement, "sim");
  EXPECT_THAT(expected[0].peers, ElementsAre("controller", "recorder"));

  std::map<std::string, Health> health;
  auto add = [&](const std::string& name, const std::string& topic, bool writer, uint32_t matched) {
    EndpointMatch* m = health[name].add_endpoints();
    m->set_topic(topic);
    m->set_writer(writer);
    m->set_matched(matched);
  };
  add("sim", "sensors", true, 1);
  add("controller", "sensors", false, 1);
  const auto pending = Unmatched(expected, health);
  ASSERT_EQ(pending.size(), 2u);
  EXPECT_EQ(pending[0],
            "sim's writer of 'sensors' has matched 1 of 2 readers (controller, recorder)");
  EXPECT_EQ(pending[1], "recorder's reader of 'sensors': no heartbeat from recorder yet");
  add("recorder", "sensors", false, 1);
  health["sim"].mutable_endpoints(0)->set_matched(2);
  EXPECT_THAT(Unmatched(expected, health), IsEmpty());
}

TEST(WiringTest, AnOptionalReaderThatWasNeverCreatedDoesNotHoldTheStart) {
  Endpoint optional = Sub("sensors");
  optional.optional = true;
  const auto expected = ExpectedMatches({P("sim", {Pub("sensors")}), P("recorder", {optional})});
  std::map<std::string, Health> health;
  EndpointMatch* m = health["sim"].add_endpoints();
  m->set_topic("sensors");
  m->set_writer(true);
  m->set_matched(0);
  // No heartbeat from the recorder yet: the sim's writer waits for it.
  EXPECT_THAT(Unmatched(expected, health),
              Contains(HasSubstr("sim's writer of 'sensors' has matched 0 of 1")));
  // Its heartbeat, without that reader: nobody waits for it.
  health["recorder"].set_service("recorder");
  EXPECT_THAT(Unmatched(expected, health), IsEmpty());
}

TEST(WiringTest, ParsesADescribeTable) {
  Placement p;
  ParseDescribe(R"({"service":"direx-sim","component":"sim","drives_time":true,"topics":[
      {"topic":"sensors","type":"direx.SensorSample","direction":"publish","qos":"stream"},
      {"topic":"models","type":"direx.Model","direction":"subscribe","qos":"bulk","optional":true}]})",
                p);
  EXPECT_EQ(p.component, "sim");
  EXPECT_TRUE(p.drives_time);
  ASSERT_EQ(p.endpoints.size(), 2u);
  EXPECT_TRUE(p.endpoints[0].publishes);
  EXPECT_TRUE(p.endpoints[1].optional);
  Placement bad;
  EXPECT_THROW(ParseDescribe("{", bad), std::runtime_error);
}

}  // namespace
}  // namespace direx::launch
