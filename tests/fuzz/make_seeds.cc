// Writes the seed corpora of the fuzz targets into tests/fuzz/corpus/<target>/
// (committed; run again only when a format changes):
//   build-fuzz/fuzz/fuzz_make_seeds tests/fuzz/corpus
// Seeds are small real inputs: envelopes of core-topic messages, spec texts
// with overrides, a recording of two channels (closed, and cut short), and
// two trained models (batch and incremental loading).
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "learner/conceptor.h"
#include "learner/model_io.h"
#include "learner/signals.h"
#include "monitor/mcap_writer.h"
#include "monitor/proto_schema.h"
#include "services/runtime/core_topics.h"

namespace fs = std::filesystem;

namespace {

void Put(const fs::path& file, const std::string& bytes) {
  fs::create_directories(file.parent_path());
  std::ofstream(file, std::ios::binary) << bytes;
}

std::string Envelope(const std::string& body) {
  std::string out("\x00\x01\x00\x00", 4);
  const auto n = static_cast<uint32_t>(body.size());
  out.append(reinterpret_cast<const char*>(&n), 4);
  out += body;
  out.append((4 - body.size() % 4) % 4, '\0');
  return out;
}

direx::SensorSample Sensor(uint32_t robot, uint64_t tick) {
  direx::SensorSample s;
  s.set_robot_id(robot);
  s.set_tick(tick);
  for (int i = 0; i < 3; ++i) s.add_values(0.1 * i - 0.05);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_make_seeds CORPUS_DIR\n";
    return 2;
  }
  const fs::path root = argv[1];
  const auto topics = direx::core_topics();
  auto topic_index = [&](const std::string& name) {
    for (size_t i = 0; i < topics.size(); ++i)
      if (topics[i].name == name) return static_cast<char>(i);
    return char{0};
  };
  // envelope: selector byte (topic index, +0x80 for the recorder's path), payload.
  direx::MotorCommand m;
  m.set_robot_id(2);
  m.set_tick(9);
  m.add_values(0.5);
  m.add_values(-0.25);
  const std::string sensor = Sensor(1, 42).SerializeAsString();
  Put(root / "envelope/sensor", topic_index("sensors") + Envelope(sensor));
  Put(root / "envelope/sensor_recorder",
      static_cast<char>(topic_index("sensors") | 0x80) + Envelope(sensor));
  Put(root / "envelope/motor", topic_index("motors") + Envelope(m.SerializeAsString()));
  std::string big_endian = Envelope(m.SerializeAsString());
  big_endian[1] = 0;
  std::swap(big_endian[4], big_endian[7]);
  std::swap(big_endian[5], big_endian[6]);
  Put(root / "envelope/motor_big_endian", topic_index("motors") + big_endian);
  Put(root / "envelope/not_an_envelope", std::string("\x01garbage", 8));

  // spec: text, then "--set" and one override per line.
  Put(root / "spec/minimal", "name: \"fuzz\"\nduration_s: 2\nrobots { id: 0 }\n");
  Put(root / "spec/overrides",
      "time_mode: FREE_RUNNING\ncontroller { eps_c: 0.1 }\n--set\nsim.control_dt=0.01\n"
      "robots[0].kind=HEXAPOD\nnetwork.interfaces=127.0.0.1,10.0.0.2\nsecurity.enabled=true\n");
  for (const auto& entry : fs::directory_iterator(DIREX_SOURCE_DIR "/deploy/experiments")) {
    if (entry.path().extension() != ".pbtxt") continue;
    std::ifstream in(entry.path());
    Put(root / "spec" / entry.path().stem(), std::string(std::istreambuf_iterator<char>(in), {}));
  }

  // mcap: two channels with their schemas, closed cleanly, and a copy cut short.
  {
    const fs::path path = root / "mcap/two_channels";
    fs::create_directories(path.parent_path());
    direx::monitor::mcap::WriterOptions options;
    options.chunk_size = 256;  // several chunks in a small file
    direx::monitor::mcap::Writer w(path.string(), options);
    const auto s1 =
        w.AddSchema("direx.SensorSample", "protobuf",
                    direx::monitor::FileDescriptorSetFor(direx::SensorSample::descriptor()));
    const auto c1 = w.AddChannel(s1, "sensors", "protobuf", {{"qos", "stream"}});
    const auto s2 =
        w.AddSchema("direx.MotorCommand", "protobuf",
                    direx::monitor::FileDescriptorSetFor(direx::MotorCommand::descriptor()));
    const auto c2 = w.AddChannel(s2, "motors", "protobuf");
    for (uint32_t i = 0; i < 4; ++i) {
      w.Write(c1, i, 1000 * i, 1000 * i, Sensor(0, i).SerializeAsString());
      m.set_tick(i);
      w.Write(c2, i, 1000 * i + 1, 1000 * i + 1, m.SerializeAsString());
    }
    w.Close();
    std::ifstream in(path, std::ios::binary);
    const std::string bytes(std::istreambuf_iterator<char>(in), {});
    Put(root / "mcap/truncated", bytes.substr(0, bytes.size() * 2 / 3));
  }

  // model: a small trained conceptor network, batch and incremental.
  {
    using namespace direx::learner;
    EsnParams p;
    p.reservoir_size = 12;
    p.density = 1.0;
    p.seed = 3;
    const EsnModel res = MakeReservoir(p);
    LoadingParams loading;
    loading.washout = 20;
    const ConceptorNetwork net = LoadPatterns(res, {Sine(120, 8.83)}, {"sine"}, {10.0}, loading);
    direx::Model proto;
    proto.set_robot_id(1);
    proto.set_version(1);
    ToProto(net, &proto);
    Put(root / "model/batch", proto.SerializeAsString());
    ConceptorNetwork inc;
    p.density = 0.3;
    inc.reservoir = MakeReservoir(p);
    LoadIncrementally(inc, Sine(120, 8.83), "sine", 10.0, loading);
    direx::Model proto2;
    ToProto(inc, &proto2);
    Put(root / "model/incremental", proto2.SerializeAsString());
  }
  std::cout << "seeds written to " << root << "\n";
  return 0;
}
