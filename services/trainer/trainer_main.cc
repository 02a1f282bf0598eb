// direx-trainer: the conceptor trainer component (services/trainer/trainer_component.h)
// as a DDS service, or offline on a recording through the same component:
//
//   direx-trainer --spec RUN/spec.pbtxt                      (live, started by direx run)
//   direx-trainer --from-recording RUN/recording.mcap [--spec RUN/spec.pbtxt] [--out DIR]
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstring>
#include <filesystem>
#include <iostream>

#include "monitor/replay.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/spec.h"
#include "services/trainer/trainer_component.h"

namespace {

int Offline(int argc, char** argv) {
  namespace fs = std::filesystem;
  CLI::App app{"direx-trainer --from-recording: trains on a recording with the live code"};
  std::string recording, spec_path, out;
  app.add_option("--from-recording", recording, "MCAP recording of a run")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--spec", spec_path, "Experiment spec (default: spec.pbtxt beside the recording)");
  app.add_option("--out", out,
                 "Folder for model_<robot>.pb and trainer_<robot>.json "
                 "(default: <recording's folder>/offline)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const fs::path dir = fs::path(recording).parent_path();
  if (spec_path.empty()) spec_path = (dir / "spec.pbtxt").string();
  if (out.empty()) out = (dir / "offline").string();
  direx::ExperimentSpec spec;
  try {
    spec = direx::load_spec(spec_path, {});
    direx::trainer::TrainerKind().check(spec);
  } catch (const std::exception& e) {
    std::cerr << "direx-trainer: " << e.what() << "\n";
    return 2;
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) {
    std::cerr << "direx-trainer: cannot create " << out << ": " << ec.message() << "\n";
    return 2;
  }
  auto log = spdlog::default_logger();
  direx::Counters counters;
  std::unique_ptr<direx::Bus> bus = direx::make_memory_bus();
  direx::ComponentContext context{*bus, spec, {}, counters, *log, false};
  direx::trainer::TrainerComponent trainer(context, out);
  direx::monitor::ReplayOptions options;
  options.as_fast_as_possible = true;
  options.topics = {"sensors",
                    spec.trainer().motor_topic().empty() ? "motors" : spec.trainer().motor_topic()};
  options.wait_for_readers_s = 0;
  options.wait_for_acknowledgments_s = 0;
  const auto stats = direx::monitor::Replay(*bus, recording, options);
  trainer.Finish();
  std::cout << "direx-trainer: " << stats.published << " messages replayed in " << stats.wall_s
            << " s; " << counters["paired_steps"].load() << " steps paired; results in " << out
            << "\n";
  return counters["models_published"].load() > 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--from-recording") == 0) return Offline(argc, argv);
  }
  return direx::run_component_service(direx::trainer::TrainerKind(), argc, argv);
}
