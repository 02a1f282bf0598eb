// The homeokinetic controller as a component (services/runtime/component.h).
//
// Topics (ControllerKind().topics(spec) is the table):
//   subscribes  sensors           SensorSample     stream   x_t of every served robot
//   publishes   exploration       MotorCommand     command  the motor proposal y_t for tick t
//               motors            MotorCommand     command  the same, with ownership strength
//                                                           controller.ownership_strength; only
//                                                           when controller.drive_motors
//               controller_state  ControllerState  stream   TLE, |xi|^2, running means, the
//                                                           runtime parameters in force; C, A, h
//                                                           every controller.matrix_decimation
//   subscribes  parameters        ParameterRequest command  runtime parameters (optional)
//   publishes   parameter_replies ParameterReply   stream   one answer per request and robot
//
// Runtime parameters (idl/parameter.proto): requests with component
// "controller" and a name of kRuntimeParameters ("eps_c", "eps_a",
// "noise.strength", field paths of idl/controller_config.proto) are checked
// against that field's (direx.range), the spec's own check
// (services/runtime/spec_check.h), and applied between two ticks: the next
// sample is stepped with the new value, and its controller_state shows it. A
// refused value (out of range, NaN, an unknown name) changes nothing; the
// reply says why and the health counter `parameters_refused` counts it
// (`parameters_set` the accepted ones). Requests of other components or for
// robots it does not serve are not answered here.
//
// For every robot it serves it runs one Homeokinesis (homeokinesis.h) and one
// SensorNoise (sensor_noise.h), created on the robot's first sample, seeded
// with derive_seed(spec.seed, "controller" / "sensor_noise", robot); with
// controller.motor_output COLORED_NOISE the command is a third SensorNoise on a zero
// vector (derive_seed(spec.seed, "motor_noise", robot)) instead of y, and with AR_NOISE
// it is a MotorNoise (motor_noise.h, controller.motor_noise, the same seed). Each tick
// is answered once: a repeated or older sample of the same episode (a late
// joiner's history) is counted as `stale_samples` and not stepped. Samples of
// robots it does not serve, of the wrong size or without sizes are counted
// (`unserved_robot_samples`, `bad_sample_size`), never fatal.
//
// What a foreign or broken writer sends cannot derail a robot's stream: a
// sample with a NaN or infinite value is dropped (`dropped_nonfinite_samples`)
// before it can move the tick, and a tick more than kMaxTickJump away from the
// robot's last one (or an episode that is not the current one or the next) is
// dropped as `bogus_ticks`. Only kResyncRun such samples in a row, each the
// tick after the one before, move the stream there (a sim restarted at another
// tick).
#ifndef DIREX_SERVICES_CONTROLLER_CONTROLLER_COMPONENT_H_
#define DIREX_SERVICES_CONTROLLER_CONTROLLER_COMPONENT_H_

#include <map>
#include <memory>
#include <mutex>
#include <set>

#include "direx/idl/controller.pb.h"
#include "direx/idl/controller_config.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/parameter.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/controller/runtime_parameters.h"
#include "services/runtime/component.h"
#include "services/runtime/topic.h"

namespace direx::controller {

const ComponentKind& ControllerKind();

class ControllerComponent final : public Component {
 public:
  explicit ControllerComponent(ComponentContext& context);
  ~ControllerComponent() override;
  void run(const std::function<bool()>& stop) override;

  // Samples answered so far (all robots).
  uint64_t steps() const { return steps_.load(); }

 private:
  struct RobotLoop;
  // The depth of a stream's history (docs/runtime.md): a late joiner's first
  // sample is at most this far behind, a real stream never jumps further.
  static constexpr int64_t kMaxTickJump = 1024;
  static constexpr int kResyncRun = 8;

  void OnSensors(const SensorSample& sample);
  void OnParameter(const ParameterRequest& request);
  RobotLoop* LoopFor(const SensorSample& sample);
  // Checks and applies one request to one robot; fills the reply.
  void SetParameter(uint32_t robot, const ParameterRequest& request, ParameterReply& reply);

  const ExperimentSpec& spec_;
  spdlog::logger& log_;
  std::set<uint32_t> served_;
  double control_dt_ = 0.01;
  std::atomic<uint64_t>& steps_;
  std::atomic<uint64_t>& skipped_;
  std::atomic<uint64_t>& wrong_size_;
  std::atomic<uint64_t>& foreign_;
  std::atomic<uint64_t>& stale_;
  std::atomic<uint64_t>& nonfinite_;
  std::atomic<uint64_t>& bogus_;
  std::atomic<uint64_t>& parameters_set_;
  std::atomic<uint64_t>& parameters_refused_;

  std::unique_ptr<Publisher<MotorCommand>> exploration_;
  std::unique_ptr<Publisher<MotorCommand>> motors_;  // null unless drive_motors
  std::unique_ptr<Publisher<ControllerState>> state_;
  std::mutex mutex_;  // the loops; samples of all robots arrive on bus threads
  std::map<uint32_t, std::unique_ptr<RobotLoop>> loops_;
  // Per served robot: the spec's controller config with the accepted runtime
  // parameters (a robot's loop is built from it on its first sample).
  std::map<uint32_t, ControllerConfig> configs_;
  std::unique_ptr<Publisher<ParameterReply>> replies_;
  // Last: their callbacks may run as soon as they exist.
  std::unique_ptr<Subscriber<ParameterRequest>> parameters_;
  std::unique_ptr<Subscriber<SensorSample>> sensors_;
};

}  // namespace direx::controller

#endif  // DIREX_SERVICES_CONTROLLER_CONTROLLER_COMPONENT_H_
