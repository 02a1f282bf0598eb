// `direx-monitor bridge` against real runs, with real clients: npm
// @foxglove/ws-protocol counts and decodes what a lock-step run published
// (and what a replay of its recording serves), and the live view page in
// Debian's headless Chromium (playwright-core) plots, draws, pauses, steps
// and resumes a run, changes the controller's learning rate (and is refused
// an out-of-range one) and chooses a primitive. Each test takes its DDS domain from
// tests/support/domain.h; the bridge listens on 127.0.0.1 only.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "direx/idl/controller.pb.h"
#include "direx/idl/episode.pb.h"
#include "direx/idl/metric.pb.h"
#include "direx/idl/model.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/parameter.pb.h"
#include "direx/idl/pose.pb.h"
#include "direx/idl/sensor.pb.h"
#include "learner/model_io.h"
#include "learner/primitives.h"
#include "monitor/mcap_reader.h"
#include "tests/support/domain.h"
#include "tests/support/process.h"
#include "tests/support/wait.h"

namespace direx::monitor {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;
using nlohmann::json;

const std::string kJs = std::string(DIREX_SOURCE_DIR) + "/tests/monitor/js";
const std::string kSpec =
    std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_homeokinesis.pbtxt";

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

std::string LastLine(const std::string& text) {
  const auto lines = Lines(text);
  return lines.empty() ? "" : lines.back();
}

// The DDS settings that put a bridge and a run together.
std::vector<std::string> Where(const std::string& partition) {
  return {"--set", "domain_id=" + std::to_string(direx::testing::unique_domain_id()), "--set",
          "partition=" + partition};
}

// A scratch folder of this test process: bridge tests of other checkouts may
// run at the same time on this machine, and must not remove each other's runs.
std::string Scratch(const std::string& name) {
  return ::testing::TempDir() + name + "_" + std::to_string(getpid());
}

std::string Partition(const std::string& test) {
  return "bridge-" + test + "-" + std::to_string(getpid());
}

// The last complete line of `text` that starts with `prefix`, parsed.
json LastLineStarting(const std::string& text, const std::string& prefix) {
  const auto lines = Lines(text);
  for (auto it = lines.rbegin(); it != lines.rend(); ++it) {
    if (it->rfind(prefix, 0) != 0) continue;
    const json j = json::parse(*it, nullptr, false);
    if (j.is_object()) return j;
  }
  ADD_FAILURE() << "no line starting with " << prefix << " in:\n" << text;
  return json::object();
}

// Starts a bridge and returns its port (from its first stdout line).
int StartedPort(Process& bridge) {
  EXPECT_TRUE(bridge.wait_for_stdout("\"port\":", 60s)) << bridge.describe();
  return LastLineStarting(bridge.stdout_text(), "{\"page\"").value("port", 0);
}

std::unique_ptr<Process> Node(const std::vector<std::string>& args) {
  std::vector<std::string> all{"node"};
  all.insert(all.end(), args.begin(), args.end());
  return std::make_unique<Process>("/usr/bin/env", all);
}

// Messages per topic in a recording.
std::map<std::string, std::uint64_t> Counts(const fs::path& recording) {
  std::map<std::string, std::uint64_t> out;
  mcap::Reader reader(recording.string());
  reader.Scan([&](const mcap::Channel& c, const mcap::Schema*, const mcap::MessageView&) {
    ++out[c.topic];
  });
  return out;
}

std::string CountsLine(const std::map<std::string, std::uint64_t>& counts) {
  return "\"counts\":{\"sensors\":" + std::to_string(counts.at("sensors")) +
         ",\"controller_state\":" + std::to_string(counts.at("controller_state")) + "}";
}

// Stops a Foxglove client and returns its last counts line.
json Stopped(Process& client) {
  client.signal(SIGTERM);
  EXPECT_EQ(client.wait_exit(30s).value_or(-1), 0) << client.describe();
  return LastLineStarting(client.stdout_text(), "{\"event\":\"counts\"");
}

TEST(Bridge, FoxgloveClientDecodesEveryMessageOfALockStepRunAndOfItsReplay) {
  // The bridge is a service of the run, started first: it reports READY once
  // the client subscribed, and the start barrier waits for its readers, so
  // the client sees the whole run.
  const std::string dir = Scratch("bridge_foxglove");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string port_file = dir + "/port";
  const std::string spec = dir + "/spec.pbtxt";
  {
    std::ifstream in(kSpec);
    std::stringstream text;
    text << in.rdbuf();
    std::ofstream(spec)
        << text.str() << "\n"
        << "services { name: \"bridge\" binary: \"direx-monitor\" args: \"bridge\" "
           "args: \"--port\" args: \"0\" args: \"--wait-subscriber\" "
           "args: \"--max-rate\" args: \"0\" "
           "args: \"--port-file\" args: \""
        << port_file << "\" }\n"
        << "services { name: \"monitor\" binary: \"direx-monitor\" args: \"record\" }\n"
        << "services { name: \"controller\" binary: \"direx-controller\" }\n"
        << "services { name: \"sim\" binary: \"direx-sim\" }\n";
  }
  const std::string runs = dir + "/runs";
  Process run(binary("direx"),
              {"run", spec, "--runs-dir", runs, "--duration", "3", "--quiet", "--set",
               "domain_id=" + std::to_string(direx::testing::unique_domain_id())});
  ASSERT_TRUE(
      direx::testing::wait_until([&] { return fs::exists(port_file) || !run.running(); }, 60s));
  ASSERT_TRUE(fs::exists(port_file)) << run.describe();
  int port = 0;
  std::ifstream(port_file) >> port;
  ASSERT_GT(port, 0);
  const std::string url = "ws://127.0.0.1:" + std::to_string(port);

  auto client = Node({kJs + "/foxglove_client.mjs", url, "sensors", "controller_state"});
  ASSERT_TRUE(client->wait_for_stdout("\"event\":\"subscribed\"", 60s)) << client->describe();
  const json subscribed = LastLineStarting(client->stdout_text(), "{\"event\":\"subscribed\"");
  EXPECT_FALSE(subscribed["server"]["metadata"]["partition"].get<std::string>().empty());
  for (const char* topic :
       {"sensors", "controller_state", "motors", "poses", "health", "sim_control"}) {
    EXPECT_NE(std::find(subscribed["advertised"].begin(), subscribed["advertised"].end(), topic),
              subscribed["advertised"].end())
        << topic << " not advertised: " << subscribed.dump();
  }

  ASSERT_EQ(run.wait_exit(180s).value_or(-1), 0) << run.describe();
  const fs::path run_dir = LastLine(run.stdout_text());
  const fs::path recording = run_dir / "recording.mcap";
  const auto recorded = Counts(recording);
  ASSERT_GE(recorded.at("sensors"), 250u);
  ASSERT_EQ(recorded.at("controller_state"), recorded.at("sensors"));

  // Exactly what the sim and the controller published (the recording has it all).
  EXPECT_TRUE(client->wait_for_stdout(CountsLine(recorded), 60s))
      << "expected " << CountsLine(recorded) << "\n"
      << LastLine(client->stdout_text()) << "\n"
      << client->stderr_text();
  const json live = Stopped(*client);
  EXPECT_EQ(live["errors"], 0) << live.dump();
  EXPECT_EQ(live["ticks_out_of_order"], 0) << live.dump();
  EXPECT_EQ(live["log_time_zero"], 0) << live.dump();
  EXPECT_EQ(live["last_tick"]["sensors"], recorded.at("sensors") - 1) << live.dump();
  // The launcher stopped the bridge; its last line has its counters.
  std::ifstream log(run_dir / "logs" / "bridge.log");
  std::string line, last_json;
  while (std::getline(log, line)) {
    if (line.rfind("{\"decimated\"", 0) == 0) last_json = line;
  }
  ASSERT_FALSE(last_json.empty()) << "no counters in " << (run_dir / "logs" / "bridge.log");
  EXPECT_EQ(json::parse(last_json)["dropped"], 0) << last_json;
  EXPECT_EQ(json::parse(last_json)["decimated"], 0) << last_json;

  // The recording replayed with its timing, at twice the speed.
  std::vector<std::string> replay_args{
      "bridge",
      "--port",
      "0",
      "--replay",
      recording.string(),
      "--rate",
      "2",
      "--wait-subscriber",
      "--max-rate",
      "0",
      "--set",
      "domain_id=" + std::to_string(direx::testing::unique_domain_id())};
  Process replay(binary("direx-monitor"), replay_args);
  const int replay_port = StartedPort(replay);
  ASSERT_GT(replay_port, 0);
  auto replay_client =
      Node({kJs + "/foxglove_client.mjs", "ws://127.0.0.1:" + std::to_string(replay_port),
            "sensors", "controller_state"});
  ASSERT_TRUE(replay_client->wait_for_stdout("\"event\":\"subscribed\"", 60s))
      << replay_client->describe();
  ASSERT_TRUE(replay.wait_for_stdout("\"replayed\":", 60s)) << replay.describe();
  EXPECT_TRUE(replay_client->wait_for_stdout(CountsLine(recorded), 60s))
      << "expected " << CountsLine(recorded) << "\n"
      << LastLine(replay_client->stdout_text());
  const json replayed = Stopped(*replay_client);
  EXPECT_EQ(replayed["errors"], 0) << replayed.dump();
  EXPECT_EQ(replayed["ticks_out_of_order"], 0) << replayed.dump();
  const json timing = LastLineStarting(replay.stdout_text(), "{\"channels\"");
  // Never faster than the recorded timing allows at rate 2.
  EXPECT_GE(timing["wall_s"].get<double>(), 0.95 * timing["recorded_s"].get<double>() / 2)
      << timing.dump();
  EXPECT_GT(timing["recorded_s"].get<double>(), 1.0) << timing.dump();
  replay.signal(SIGTERM);
  EXPECT_EQ(replay.wait_exit(30s).value_or(-1), 0) << replay.describe();
}

// A message of `topic` in the recording for which `match` holds, parsed.
template <class Msg, class Match>
std::optional<Msg> Find(const fs::path& recording, const std::string& topic, Match match) {
  std::optional<Msg> found;
  mcap::Reader reader(recording.string());
  reader.Scan([&](const mcap::Channel& c, const mcap::Schema*, const mcap::MessageView& m) {
    if (c.topic != topic || found) return;
    Msg msg;
    if (msg.ParseFromArray(m.data.data(), static_cast<int>(m.data.size())) && match(msg))
      found = msg;
  });
  return found;
}

TEST(Bridge, LivePageInChromiumPlotsDrawsPausesStepsAndResumesARun) {
  const std::string partition = Partition("page");
  const auto where = Where(partition);
  std::vector<std::string> args{"bridge", "--port", "0"};
  args.insert(args.end(), where.begin(), where.end());
  Process bridge(binary("direx-monitor"), args);
  const int port = StartedPort(bridge);
  ASSERT_GT(port, 0);

  // A run paced at real time, long enough for the whole session with the
  // page; it is stopped when the page is done.
  const std::string runs = Scratch("bridge_page_runs");
  fs::remove_all(runs);
  std::vector<std::string> run_args{"run",
                                    kSpec,
                                    "--runs-dir",
                                    runs,
                                    "--duration",
                                    "600",
                                    "--quiet",
                                    "--set",
                                    "time_mode=FREE_RUNNING",
                                    "--set",
                                    "sim.real_time_factor=1"};
  run_args.insert(run_args.end(), where.begin(), where.end());
  Process run(binary("direx"), run_args);

  const fs::path shots = fs::path(DIREX_BUILD_DIR) / "test-output";
  fs::create_directories(shots);
  const fs::path screenshot = shots / "live_view.png";
  fs::remove(screenshot);
  auto page = Node({kJs + "/live_page.mjs", "http://127.0.0.1:" + std::to_string(port) + "/",
                    screenshot.string()});
  const auto page_code = page->wait_exit(400s);
  run.signal(SIGINT);
  EXPECT_TRUE(run.wait_exit(60s).has_value()) << run.describe();
  ASSERT_EQ(page_code.value_or(-1), 0) << page->describe();
  const json r = LastLineStarting(page->stdout_text(), "{\"timing_ms\"");
  EXPECT_TRUE(fs::exists(screenshot)) << screenshot;
  std::cout << "screenshot: " << screenshot.string() << "\ntimings: " << r["timing_ms"].dump()
            << std::endl;
  EXPECT_TRUE(r["view_error"].is_null()) << "no 3D view: " << r["view_error"];
  EXPECT_EQ(r["decode_errors"], 0);

  // Paused: simulated time stood across two heartbeats; STEP 10 gave exactly
  // 10 more samples; RESUME restarted it.
  const auto paused = r["paused"]["tick"].get<std::uint64_t>();
  EXPECT_EQ(r["paused"]["tick_later"], paused) << r["paused"].dump();
  EXPECT_EQ(r["paused"]["steps"], r["paused"]["steps_later"]) << r["paused"].dump();
  EXPECT_EQ(r["stepped"]["tick"], paused + 10);
  EXPECT_GT(r["resumed"]["tick"].get<std::uint64_t>(), paused + 10);

  // What the page plotted and drew is what the run published.
  std::vector<fs::path> folders;
  for (const auto& e : fs::directory_iterator(runs)) folders.push_back(e.path());
  ASSERT_EQ(folders.size(), 1u);
  const fs::path recording = folders[0] / "recording.mcap";
  const auto tick = r["plotted"]["tick"].get<std::uint64_t>();
  EXPECT_EQ(tick, paused);
  const auto state = Find<ControllerState>(
      recording, "controller_state",
      [&](const ControllerState& s) { return s.robot_id() == 0 && s.tick() == tick; });
  ASSERT_TRUE(state.has_value()) << "no controller_state of tick " << tick;
  EXPECT_EQ(r["plotted"]["tle"].get<double>(), state->tle());
  EXPECT_EQ(r["plotted"]["tleMean"].get<double>(), state->tle_mean());

  const auto pose_tick = r["pose"]["tick"].get<std::uint64_t>();
  EXPECT_LE(pose_tick, paused);
  EXPECT_GT(pose_tick + 5, paused);  // poses come every 4 steps
  const auto pose = Find<PoseFrame>(recording, "poses", [&](const PoseFrame& f) {
    return f.robot_id() == 0 && f.tick() == pose_tick;
  });
  ASSERT_TRUE(pose.has_value()) << "no pose of tick " << pose_tick;
  const json& drawn = r["pose"]["drawn"]["0"];
  ASSERT_EQ(drawn.size(), static_cast<std::size_t>(pose->bodies_size()));
  for (int i = 0; i < pose->bodies_size(); ++i) {
    const BodyPose& b = pose->bodies(i);
    EXPECT_EQ(drawn[i]["name"], b.name());
    EXPECT_EQ(drawn[i]["position"][0].get<double>(), b.p().x());
    EXPECT_EQ(drawn[i]["position"][1].get<double>(), b.p().y());
    EXPECT_EQ(drawn[i]["position"][2].get<double>(), b.p().z());
    EXPECT_NEAR(drawn[i]["quaternion"][3].get<double>(), b.q().w(), 1e-12);
  }
  bridge.signal(SIGTERM);
  EXPECT_EQ(bridge.wait_exit(30s).value_or(-1), 0) << bridge.describe();
}

// Issue 16: a runtime parameter from the page. The controller takes a value
// in range at the next tick (controller_state shows it, the recording proves
// the tick before still had the old one) and refuses an out-of-range one with
// the spec's message, which the page shows.
TEST(Bridge, LivePageSetsTheLearningRateAtTheNextTickAndShowsARefusal) {
  const std::string partition = Partition("params");
  const auto where = Where(partition);
  std::vector<std::string> args{"bridge", "--port", "0"};
  args.insert(args.end(), where.begin(), where.end());
  Process bridge(binary("direx-monitor"), args);
  const int port = StartedPort(bridge);
  ASSERT_GT(port, 0);
  const std::string runs = Scratch("bridge_params_runs");
  fs::remove_all(runs);
  std::vector<std::string> run_args{"run",
                                    kSpec,
                                    "--runs-dir",
                                    runs,
                                    "--duration",
                                    "600",
                                    "--quiet",
                                    "--set",
                                    "time_mode=FREE_RUNNING",
                                    "--set",
                                    "sim.real_time_factor=1"};
  run_args.insert(run_args.end(), where.begin(), where.end());
  Process run(binary("direx"), run_args);

  const fs::path shots = fs::path(DIREX_BUILD_DIR) / "test-output";
  fs::create_directories(shots);
  const fs::path screenshot = shots / "live_view_parameters.png";
  fs::remove(screenshot);
  auto page = Node({kJs + "/live_params.mjs", "http://127.0.0.1:" + std::to_string(port) + "/",
                    screenshot.string(), "0.5", "7"});
  const auto page_code = page->wait_exit(300s);
  run.signal(SIGINT);
  EXPECT_TRUE(run.wait_exit(60s).has_value()) << run.describe();
  bridge.signal(SIGTERM);
  EXPECT_EQ(bridge.wait_exit(30s).value_or(-1), 0) << bridge.describe();
  ASSERT_EQ(page_code.value_or(-1), 0) << page->describe();
  const json r = LastLineStarting(page->stdout_text(), "{\"timing_ms\"");
  std::cout << "screenshot: " << screenshot.string() << "\ntimings: " << r["timing_ms"].dump()
            << std::endl;
  EXPECT_TRUE(fs::exists(screenshot)) << screenshot;
  EXPECT_EQ(r["decode_errors"], 0);

  // Before: the library default of the motor-space form.
  EXPECT_EQ(r["before"]["eps_c"], 0.1) << r["before"].dump();
  // Accepted, from the next tick, and shown in force from that tick.
  const json& ok = r["accepted"];
  ASSERT_TRUE(ok["accepted"].get<bool>()) << ok.dump();
  EXPECT_EQ(ok["current"], 0.5);
  EXPECT_EQ(ok["name"], "eps_c");
  const auto effective = ok["effective_tick"].get<std::uint64_t>();
  const auto episode = ok["episode"].get<std::uint64_t>();
  EXPECT_NE(r["accepted_text"].get<std::string>().find("accepted, from tick " +
                                                       std::to_string(effective)),
            std::string::npos)
      << r["accepted_text"];
  EXPECT_GE(r["in_force"]["tick"].get<std::uint64_t>(), effective);
  // Refused: the spec's range message on the page; the value stays.
  const json& no = r["refused"];
  EXPECT_FALSE(no["accepted"].get<bool>()) << no.dump();
  EXPECT_EQ(no["message"], "controller.eps_c = 7: must be in [0, 5]");
  EXPECT_EQ(no["current"], 0.5);
  EXPECT_EQ(r["refused_text"], "robot 0: refused: controller.eps_c = 7: must be in [0, 5]");
  EXPECT_EQ(r["refused_class"], "reply refused");
  EXPECT_EQ(r["after_refusal"], 0.5);
  // The primitive choice went through the bridge onto the bus and back.
  EXPECT_EQ(r["option"]["option"], 0) << r["option"].dump();

  // The recording: the tick before the effective one was stepped with the old
  // rate, the effective one with the new (so "at the next tick", exactly).
  std::vector<fs::path> folders;
  for (const auto& e : fs::directory_iterator(runs)) folders.push_back(e.path());
  ASSERT_EQ(folders.size(), 1u);
  const fs::path recording = folders[0] / "recording.mcap";
  ASSERT_GT(effective, 0u);
  const auto at = [&](std::uint64_t tick) {
    return Find<ControllerState>(recording, "controller_state", [&](const ControllerState& s) {
      return s.robot_id() == 0 && s.episode() == episode && s.tick() == tick;
    });
  };
  const auto before = at(effective - 1), after = at(effective);
  ASSERT_TRUE(before.has_value() && after.has_value()) << "tick " << effective;
  EXPECT_EQ(before->eps_c(), 0.1);
  EXPECT_EQ(after->eps_c(), 0.5);
  std::uint64_t recorded_replies = 0;
  const auto replies = Counts(recording);
  if (replies.count("parameter_replies")) recorded_replies = replies.at("parameter_replies");
  EXPECT_EQ(recorded_replies, 2u) << "one reply per request (one robot)";
  const auto refused = Find<ParameterReply>(recording, "parameter_replies",
                                            [](const ParameterReply& p) { return !p.accepted(); });
  ASSERT_TRUE(refused.has_value());
  EXPECT_EQ(refused->message(), no["message"]);
}

// Issue 16: the protocol's own `parameters` capability, from npm
// @foxglove/ws-protocol (what Foxglove Studio's parameter panel speaks): the
// bridge maps it onto `parameters`, so the controller's range check answers
// it, from the next tick as for the page.
TEST(Bridge, FoxgloveClientSetsTheControllersParametersWithItsRangeCheck) {
  const std::string partition = Partition("fox_params");
  const auto where = Where(partition);
  std::vector<std::string> args{"bridge", "--port", "0"};
  args.insert(args.end(), where.begin(), where.end());
  Process bridge(binary("direx-monitor"), args);
  const int port = StartedPort(bridge);
  ASSERT_GT(port, 0);
  const std::string runs = Scratch("bridge_fox_params_runs");
  fs::remove_all(runs);
  std::vector<std::string> run_args{"run",
                                    kSpec,
                                    "--runs-dir",
                                    runs,
                                    "--duration",
                                    "600",
                                    "--quiet",
                                    "--set",
                                    "time_mode=FREE_RUNNING",
                                    "--set",
                                    "sim.real_time_factor=1"};
  run_args.insert(run_args.end(), where.begin(), where.end());
  Process run(binary("direx"), run_args);
  auto client =
      Node({kJs + "/foxglove_params.mjs", "ws://127.0.0.1:" + std::to_string(port), "0.5", "7"});
  const auto code = client->wait_exit(200s);
  run.signal(SIGINT);
  EXPECT_TRUE(run.wait_exit(60s).has_value()) << run.describe();
  bridge.signal(SIGTERM);
  EXPECT_EQ(bridge.wait_exit(30s).value_or(-1), 0) << bridge.describe();
  ASSERT_EQ(code.value_or(-1), 0) << client->describe();
  const json r = LastLineStarting(client->stdout_text(), "{\"statuses\"");

  const auto caps = r["capabilities"];
  EXPECT_NE(std::find(caps.begin(), caps.end(), "parametersSubscribe"), caps.end()) << caps;
  // The values in force before: the motor-space form's defaults.
  EXPECT_EQ(r["before"]["controller.eps_c"], 0.1) << r["before"].dump();
  EXPECT_TRUE(r["before"].contains("controller.eps_a")) << r["before"].dump();
  EXPECT_TRUE(r["before"].contains("controller.noise.strength")) << r["before"].dump();
  // Accepted: the answer, the update and controller_state show it.
  EXPECT_EQ(r["accepted"]["value"], 0.5) << r.dump();
  EXPECT_TRUE(r["accepted"]["error"].is_null()) << r.dump();
  EXPECT_EQ(r["update"][0]["value"], 0.5) << r.dump();
  EXPECT_EQ(r["in_force"]["eps_c"], 0.5) << r.dump();
  // Refused with the spec's message (the controller's check); unchanged.
  EXPECT_EQ(r["refused"]["error"], "controller.eps_c = 7: must be in [0, 5]") << r.dump();
  EXPECT_EQ(r["refused"]["value"], 0.5) << r.dump();
  EXPECT_EQ(r["unknown"],
            "controller.nope: not a runtime parameter of the controller (eps_c, eps_a, "
            "noise.strength)")
      << r.dump();
  EXPECT_NE(r["other"].get<std::string>().find("the controller's runtime parameters only"),
            std::string::npos)
      << r.dump();
  EXPECT_EQ(r["after"], 0.5);

  // The recording: three requests from the Foxglove client on `parameters`
  // (the fourth named no controller parameter and stayed in the bridge), one
  // reply each; the accepted one from its effective tick, exactly.
  std::vector<fs::path> folders;
  for (const auto& e : fs::directory_iterator(runs)) folders.push_back(e.path());
  ASSERT_EQ(folders.size(), 1u);
  const fs::path recording = folders[0] / "recording.mcap";
  const auto counts = Counts(recording);
  EXPECT_EQ(counts.count("parameters") ? counts.at("parameters") : 0u, 3u);
  EXPECT_EQ(counts.count("parameter_replies") ? counts.at("parameter_replies") : 0u, 3u);
  const auto request = Find<ParameterRequest>(
      recording, "parameters",
      [](const ParameterRequest& q) { return q.name() == "eps_c" && q.value() == 0.5; });
  ASSERT_TRUE(request.has_value());
  EXPECT_EQ(request->source(), "foxglove");
  EXPECT_TRUE(request->all_robots());
  const auto reply = Find<ParameterReply>(
      recording, "parameter_replies",
      [&](const ParameterReply& p) { return p.request_id() == request->request_id(); });
  ASSERT_TRUE(reply.has_value());
  ASSERT_TRUE(reply->accepted()) << reply->message();
  const auto at = [&](std::uint64_t tick) {
    return Find<ControllerState>(recording, "controller_state", [&](const ControllerState& s) {
      return s.robot_id() == 0 && s.episode() == reply->episode() && s.tick() == tick;
    });
  };
  ASSERT_GT(reply->effective_tick(), 0u);
  const auto before = at(reply->effective_tick() - 1), after = at(reply->effective_tick());
  ASSERT_TRUE(before.has_value() && after.has_value()) << "tick " << reply->effective_tick();
  EXPECT_EQ(before->eps_c(), 0.1);
  EXPECT_EQ(after->eps_c(), 0.5);
  EXPECT_GE(r["in_force"]["tick"].get<std::uint64_t>(), reply->effective_tick());
}

// Every message of `topic` in the recording, parsed, in log order.
template <class Msg>
std::vector<Msg> All(const fs::path& recording, const std::string& topic) {
  std::vector<Msg> out;
  mcap::Reader reader(recording.string());
  reader.Scan([&](const mcap::Channel& c, const mcap::Schema*, const mcap::MessageView& m) {
    if (c.topic != topic) return;
    Msg msg;
    if (msg.ParseFromArray(m.data.data(), static_cast<int>(m.data.size()))) out.push_back(msg);
  });
  return out;
}

// Issue 16: the trainer's and the player's panels of the page against a run
// with a trainer and a player: the NRMSE bars are the trainer's `metrics`; a
// primitive chosen on the page is played from the tick the player reports
// (its motors before are the controller's relayed proposal, from it on the
// library's primitive k, step for step); two resets from the page are the
// episodes panel's two ended episodes, reward 0 as the recording has it.
TEST(Bridge, LivePageShowsTheTrainersNrmseSwitchesThePlayerAndShowsTheEpisodes) {
  // The bridge and the page first: the run starts once the page subscribed,
  // so that it sees the trainer's metrics (sent once) and every episode.
  const std::string partition = Partition("primitives");
  const auto where = Where(partition);
  std::vector<std::string> args{"bridge", "--port", "0"};
  args.insert(args.end(), where.begin(), where.end());
  Process bridge(binary("direx-monitor"), args);
  const int port = StartedPort(bridge);
  ASSERT_GT(port, 0);
  const fs::path shots = fs::path(DIREX_BUILD_DIR) / "test-output";
  fs::create_directories(shots);
  const fs::path screenshot = shots / "live_view_primitives.png";
  fs::remove(screenshot);
  constexpr int kCompared = 100;  // ticks of the player's motors compared with the library's
  auto page = Node({kJs + "/live_primitives.mjs", "http://127.0.0.1:" + std::to_string(port) + "/",
                    screenshot.string(), std::to_string(kCompared + 10)});
  ASSERT_TRUE(page->wait_for_stdout("{\"event\":\"subscribed\"}", 200s)) << page->describe();
  // Short: 20 s of exploration in lock-step (the trainer pairs every tick's
  // sensors and motors), 3 primitives at most, no tour (the page chooses), at 4x
  // real time; the test stops the run when the page is done.
  const std::string runs = Scratch("bridge_primitives_runs");
  fs::remove_all(runs);
  std::vector<std::string> run_args{
      "run", std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_primitives.pbtxt",
      "--runs-dir", runs, "--quiet", "--set", "duration_s=3000", "--set", "trainer.train_at_s=20",
      "--set", "trainer.max_primitives=3", "--set", "player.tour=false",
      // Paced (lock-step waits for its time too): 20 s of exploration in about 5 s,
      // not a 170 MB recording at full speed while the page catches up.
      "--set", "sim.real_time_factor=4"};
  run_args.insert(run_args.end(), where.begin(), where.end());
  Process run(binary("direx"), run_args);
  const auto page_code = page->wait_exit(400s);
  const bool run_ended = !run.running();
  run.signal(SIGINT);
  EXPECT_TRUE(run.wait_exit(300s).has_value()) << run.describe();
  bridge.signal(SIGTERM);
  EXPECT_EQ(bridge.wait_exit(30s).value_or(-1), 0) << bridge.describe();
  ASSERT_EQ(page_code.value_or(-1), 0) << page->describe() << (run_ended ? run.describe() : "");
  const json r = LastLineStarting(page->stdout_text(), "{\"timing_ms\"");
  std::cout << "screenshot: " << screenshot.string() << "\ntimings: " << r["timing_ms"].dump()
            << std::endl;
  EXPECT_TRUE(fs::exists(screenshot)) << screenshot;
  EXPECT_EQ(r["decode_errors"], 0);

  std::vector<fs::path> folders;
  for (const auto& e : fs::directory_iterator(runs)) folders.push_back(e.path());
  ASSERT_EQ(folders.size(), 1u);
  const fs::path recording = folders[0] / "recording.mcap";
  const auto metrics = All<Metric>(recording, "metrics");

  // The NRMSE bars: one per primitive, the trainer's values exactly.
  std::map<int, double> nrmse;
  int primitives = -1;
  for (const Metric& m : metrics) {
    if (m.robot_id() != 0 || m.source() != "direx-trainer") continue;
    if (m.name() == "nrmse") nrmse[std::stoi(m.labels().at("primitive"))] = m.value();
    if (m.name() == "primitives") primitives = static_cast<int>(m.value());
  }
  ASSERT_GE(primitives, 1);
  EXPECT_EQ(r["primitives"], primitives);
  ASSERT_EQ(nrmse.size(), static_cast<std::size_t>(primitives));
  ASSERT_EQ(r["nrmse"]["x"].size(), nrmse.size()) << r["nrmse"].dump();
  for (const auto& [k, v] : nrmse) {
    EXPECT_EQ(r["nrmse"]["x"][k], k);
    EXPECT_EQ(r["nrmse"]["y"][k].get<double>(), v) << "primitive " << k;
  }

  // The switch: the page's choice on the bus, the player's report of it.
  const int k = primitives - 1;
  EXPECT_EQ(r["sent"]["option"], k);
  EXPECT_EQ(r["option"]["option"], k);
  std::vector<Metric> playing;
  for (const Metric& m : metrics) {
    if (m.name() == "playing") playing.push_back(m);
  }
  ASSERT_EQ(playing.size(), 1u) << "one choice, one report";
  const std::uint64_t T = playing[0].tick();
  const std::uint64_t episode = std::stoull(playing[0].labels().at("episode"));
  EXPECT_EQ(playing[0].value(), k);
  EXPECT_EQ(playing[0].source(), "direx-player");
  EXPECT_EQ(r["playing"]["tick"], T);
  EXPECT_EQ(r["player_text"], "player: robot 0 plays primitive " + std::to_string(k) +
                                  " from tick " + std::to_string(T));

  // The player's motors: the controller's proposal relayed up to T - 1, then
  // the library's PrimitivePlayer of the recorded model playing k from a
  // fresh state on the recorded sensors, bit for bit.
  std::map<std::uint64_t, MotorCommand> motors, exploration;
  for (const MotorCommand& m : All<MotorCommand>(recording, "motors")) {
    if (m.robot_id() == 0 && m.episode() == episode && m.source() == "direx-player")
      motors[m.tick()] = m;
  }
  for (const MotorCommand& m : All<MotorCommand>(recording, "exploration")) {
    if (m.robot_id() == 0 && m.episode() == episode) exploration[m.tick()] = m;
  }
  std::map<std::uint64_t, SensorSample> sensors;
  for (const SensorSample& s : All<SensorSample>(recording, "sensors")) {
    if (s.robot_id() == 0 && s.episode() == episode) sensors[s.tick()] = s;
  }
  ASSERT_GT(T, 50u);
  int relayed = 0;
  for (std::uint64_t t = T - 50; t < T; ++t) {
    if (!motors.count(t) || !exploration.count(t)) continue;
    ++relayed;
    for (int i = 0; i < motors[t].values_size(); ++i)
      EXPECT_EQ(motors[t].values(i), exploration[t].values(i)) << "tick " << t;
  }
  EXPECT_GT(relayed, 25) << "the player relayed before T";
  const auto models = All<Model>(recording, "models");
  ASSERT_EQ(models.size(), 1u);
  const learner::ConceptorNetwork net = learner::NetworkFromProto(models[0]);
  ASSERT_TRUE(sensors.count(T)) << "tick " << T;
  const int n = sensors[T].values_size(), m = static_cast<int>(sensors[T].num_motors());
  const auto play = [&](int primitive) {
    learner::PrimitivePlayer reference(net, n, m);
    reference.Select(primitive, 0);
    std::vector<Eigen::VectorXd> out;
    Eigen::VectorXd y(m);
    for (std::uint64_t t = T; t < T + kCompared; ++t) {
      const auto it = sensors.find(t);
      if (it == sensors.end()) break;
      const Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(it->second.values().data(), n);
      reference.Step(x, y);
      out.push_back(y);
    }
    return out;
  };
  const auto expected = play(k);
  ASSERT_EQ(expected.size(), static_cast<std::size_t>(kCompared));
  for (int j = 0; j < kCompared; ++j) {
    const std::uint64_t t = T + static_cast<std::uint64_t>(j);
    ASSERT_TRUE(motors.count(t)) << "no player command of tick " << t;
    ASSERT_EQ(motors[t].values_size(), m);
    for (int i = 0; i < m; ++i) ASSERT_EQ(motors[t].values(i), expected[j][i]) << "tick " << t;
    EXPECT_NE(exploration.count(t) ? exploration[t].values(0) : 2.0, motors[t].values(0))
        << "tick " << t << ": still the controller's proposal";
  }
  // The sim applied them: the player owned `motors`.
  for (std::uint64_t t = T + 1; t <= T + kCompared; ++t) {
    if (sensors.count(t) && !sensors[t].command_source().empty()) {
      EXPECT_EQ(sensors[t].command_source(), "direx-player") << "tick " << t;
    }
  }
  if (primitives > 1) {
    // Control: another primitive gives other motors (the comparison can fail).
    const auto other = play(0);
    bool differs = false;
    for (int j = 0; j < kCompared && !differs; ++j) differs = other[j] != expected[j];
    EXPECT_TRUE(differs) << "primitives 0 and " << k << " play the same";
  }

  // The episodes panel: the two episodes the page's resets ended, with the
  // recording's reward (0: no service computes one) and length.
  std::map<std::uint64_t, double> starts;
  std::vector<Episode> ends;
  for (const Episode& e : All<Episode>(recording, "episodes")) {
    if (e.robot_id() != 0) continue;
    if (e.event() == Episode::START) starts[e.episode()] = e.sim_time();
    if (e.event() == Episode::END && e.reason() == Episode::RESET) ends.push_back(e);
  }
  ASSERT_EQ(ends.size(), 2u);
  ASSERT_EQ(r["episodes"].size(), 2u) << r["episodes"].dump();
  EXPECT_TRUE(r["episodes_before"]["list"].empty());
  EXPECT_EQ(r["episodes_before"]["info"],
            "(from `episodes`: none ended yet; no service publishes a reward yet)");
  for (std::size_t i = 0; i < ends.size(); ++i) {
    const json& shown = r["episodes"][i];
    EXPECT_EQ(shown["episode"], ends[i].episode());
    EXPECT_EQ(shown["reward"].get<double>(), ends[i].reward());
    EXPECT_EQ(ends[i].reward(), 0.0);
    ASSERT_TRUE(starts.count(ends[i].episode()));
    EXPECT_EQ(shown["length_s"].get<double>(), ends[i].sim_time() - starts[ends[i].episode()]);
    EXPECT_EQ(r["episode_bars"][0][i], ends[i].episode());
    EXPECT_EQ(r["episode_bars"][1][i].get<double>(), 0.0);
  }
  EXPECT_EQ(r["reward_info"],
            "(from `episodes`: 2 ended; no service publishes a reward yet, so it is 0)");
}

}  // namespace
}  // namespace direx::monitor
