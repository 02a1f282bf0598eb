// The conceptor trainer as a component (services/runtime/component.h; the algorithm is
// learner/primitives.h, the method docs/primitives.md).
//
// Topics (TrainerKind().topics(spec) is the table):
//   subscribes  sensors  SensorSample  stream   x_t of every served robot
//               motors   MotorCommand  command  y_t as applied (or trainer.motor_topic
//                                               "exploration": the controller's proposal)
//   publishes   models   Model         bulk     latched: the network with one primitive per
//                                               behaviour, each with its descriptor (none:
//                                               training found no behaviour)
//               metrics  Metric        stream   nrmse per primitive, primitives, distinct
//                                               behaviours, the baseline's k and agreement
//
// Per robot it pairs x_t with y_t of the robot's first episode in tick order and feeds
// them to a PrimitiveTrainer (seed derive_seed(spec.seed, "trainer", robot)). At tick
// trainer.train_at_s / control_dt (or at the end of the stream, if it ends first) it
// trains, publishes the model (version 1) and its metrics, and writes into the run
// folder model_<robot>.pb (model.pb for a one-robot run) and trainer_<robot>.json.
// The result depends only on the paired stream, so a live run and its recording
// (direx-trainer --from-recording) give the same bytes.
#ifndef DIREX_SERVICES_TRAINER_TRAINER_COMPONENT_H_
#define DIREX_SERVICES_TRAINER_TRAINER_COMPONENT_H_

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "direx/idl/metric.pb.h"
#include "direx/idl/model.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/runtime/component.h"
#include "services/runtime/topic.h"

namespace direx::trainer {

const ComponentKind& TrainerKind();

class TrainerComponent final : public Component {
 public:
  // `out_dir` overrides spec.run_dir for the files (the offline trainer's --out).
  explicit TrainerComponent(ComponentContext& context, std::string out_dir = "");
  ~TrainerComponent() override;
  void run(const std::function<bool()>& stop) override;
  // Trains every robot that has data and no model yet (the end of a stream).
  void Finish();

  // The model trained for `robot`, if any.
  bool model(uint32_t robot, Model* out) const;
  // trainer_<robot>.json's content.
  nlohmann::json report(uint32_t robot) const;

 private:
  struct RobotTrainer;
  void OnSensors(const SensorSample& s);
  void OnMotors(const MotorCommand& m);
  RobotTrainer* TrainerFor(uint32_t robot, int sensors, int motors);
  void Advance(RobotTrainer& r);
  void Train(RobotTrainer& r);
  // model_<robot>.pb (and model.pb) if `model`, and trainer_<robot>.json, into out_dir_.
  void WriteFiles(const RobotTrainer& r, const Model* model);
  void PublishMetric(uint32_t robot, const std::string& name, double value,
                     const std::string& primitive, uint64_t tick);

  const ExperimentSpec& spec_;
  spdlog::logger& log_;
  std::string out_dir_;
  std::set<uint32_t> served_;
  double control_dt_ = 0.01;
  uint64_t train_tick_ = 0;
  std::atomic<uint64_t>& paired_;
  std::atomic<uint64_t>& nonfinite_;
  std::atomic<uint64_t>& other_episode_;
  std::atomic<uint64_t>& bad_size_;
  std::atomic<uint64_t>& models_;

  std::unique_ptr<Publisher<Model>> models_pub_;
  std::unique_ptr<Publisher<Metric>> metrics_;
  mutable std::mutex mutex_;
  std::map<uint32_t, std::unique_ptr<RobotTrainer>> robots_;
  // Last: their callbacks may run as soon as they exist.
  std::unique_ptr<Subscriber<MotorCommand>> motors_;
  std::unique_ptr<Subscriber<SensorSample>> sensors_;
};

// Deterministic bytes of a model (maps sorted), as written to model.pb.
std::string SerializeModel(const Model& model);

}  // namespace direx::trainer

#endif  // DIREX_SERVICES_TRAINER_TRAINER_COMPONENT_H_
