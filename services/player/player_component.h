// The primitive player as a component (services/runtime/component.h; the algorithm is
// learner/primitives.h PrimitivePlayer, the method docs/primitives.md).
//
// Topics (PlayerKind().topics(spec) is the table):
//   subscribes  sensors      SensorSample  stream   x_t of every served robot
//               models       Model         bulk     the trainer's network (latched)
//               options      OptionChoice  command  primitive k, or a blend (option −1)
//               exploration  MotorCommand  command  the controller's proposal (relay)
//   publishes   motors       MotorCommand  command  exclusive, strength player.ownership_strength
//                                                   (above the controller's)
//               metrics      Metric        stream   "playing": an option's primitive (label
//                                                   primitive, value; −1 a blend) and the first
//                                                   tick played with it
//
// Per robot, one of three modes:
//   relay  forwards the controller's exploration y_t as its own command for tick t (so
//          the hand-over to playing happens at a tick, not at a race), until it plays;
//   play   y_t = PrimitivePlayer::Step(x_t): closed loop through the body;
//   tour   (player.tour) at tick train_at_s / control_dt of the first episode, once the
//          model is there, it answers with a reset (MotorCommand.reset_after, seed
//          derive_seed(spec.seed, "player_tour", k)) and plays primitive k = 0, 1, ... for
//          tour_play_s each on a fresh episode (the first tour_washout_s relayed while the
//          reservoir follows), then relays again. With player.attractor, each primitive
//          is played in more arms (closed loop pushed, tape, tape pushed, replay tape,
//          replay tape pushed; episode 2 + arm K + k): a pushed arm sends the sim a SimControl PUSH
//          on sim_control for its episode's tick push_at_s, and a tape arm plays, open loop and
//          looped, the motors relayed in the exploration episode from the primitive's found_at_s
//          for hold_s - settle_s (bad_tapes: a primitive without one; it then rests); a
//          replay-tape arm plays the commands of the primitive's own closed-loop arm 0,
//          tick for tick, open loop (without a push: arm 0 again, bit for bit).
// A model that does not fit the robot, an option naming a primitive that does not exist,
// or bad blend weights are logged and counted (bad_models, bad_options) and change
// nothing: the robot keeps its current behaviour.
#ifndef DIREX_SERVICES_PLAYER_PLAYER_COMPONENT_H_
#define DIREX_SERVICES_PLAYER_PLAYER_COMPONENT_H_

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "direx/idl/metric.pb.h"
#include "direx/idl/model.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/options.pb.h"
#include "direx/idl/sensor.pb.h"
#include "direx/idl/sim_control.pb.h"
#include "services/runtime/component.h"
#include "services/runtime/topic.h"

namespace direx::player {

const ComponentKind& PlayerKind();

class PlayerComponent final : public Component {
 public:
  explicit PlayerComponent(ComponentContext& context);
  ~PlayerComponent() override;
  void run(const std::function<bool()>& stop) override;

 private:
  struct RobotPlayer;
  RobotPlayer& PlayerFor(uint32_t robot);
  void OnSensors(const SensorSample& s);
  void OnExploration(const MotorCommand& m);
  void OnModel(const Model& m);
  void OnOption(const OptionChoice& o);
  void Apply(RobotPlayer& r, const OptionChoice& o);
  void TryAnswer(RobotPlayer& r);
  bool Install(RobotPlayer& r);
  void Publish(RobotPlayer& r, uint64_t tick, bool reset, uint64_t reset_seed);
  // The attractor test (player.attractor): the relayed exploration motors, each
  // primitive's stretch of them, and the tape's command for `tick`.
  void Record(RobotPlayer& r, uint64_t tick);
  void CutTapes(RobotPlayer& r);
  void PlayTape(RobotPlayer& r, uint64_t tick);
  void RecordReplay(RobotPlayer& r, uint64_t tick);
  void PlayReplayTape(RobotPlayer& r, uint64_t tick);

  // One arm of the tour (idl/learner_config.proto TourPerturbation): what drives the robot,
  // pushed or not.
  enum class Source {
    kClosedLoop,  // the primitive, closed loop
    kHoldTape,    // the motors of its hold in the exploration, open loop, looped
    kReplayTape,  // the motors of its own closed-loop replay (arm 0), open loop
  };
  struct Arm {
    Source source = Source::kClosedLoop;
    bool pushed = false;
    std::string name() const {
      const char* base = source == Source::kClosedLoop ? "closed loop"
                         : source == Source::kHoldTape ? "tape"
                                                       : "replay tape";
      return std::string(base) + (pushed ? ", pushed" : "");
    }
  };

  const ExperimentSpec& spec_;
  spdlog::logger& log_;
  std::set<uint32_t> served_;
  double control_dt_ = 0.01;
  uint64_t tour_tick_ = 0;
  uint64_t play_ticks_ = 0, washout_ticks_ = 0;
  int morph_default_ = 0;
  std::vector<Arm> arms_;    // [0] the plain tour
  uint64_t push_tick_ = 0;   // of a pushed arm's episode
  bool tapes_ = false;       // player.attractor.tape: the tape arms are played
  uint64_t tape_ticks_ = 0;  // a tape's length (hold_s - settle_s); 0 = to the episode's end
  std::atomic<uint64_t>& played_;
  std::atomic<uint64_t>& relayed_;
  std::atomic<uint64_t>& bad_models_;
  std::atomic<uint64_t>& bad_options_;
  std::atomic<uint64_t>& bad_samples_;
  std::atomic<uint64_t>& bad_tapes_;

  std::unique_ptr<Publisher<MotorCommand>> motors_;
  std::unique_ptr<Publisher<Metric>> metrics_;
  std::unique_ptr<Publisher<SimControl>> sim_control_;  // pushed arms only
  std::mutex mutex_;
  std::map<uint32_t, std::unique_ptr<RobotPlayer>> robots_;
  // Last: their callbacks may run as soon as they exist.
  std::unique_ptr<Subscriber<Model>> models_;
  std::unique_ptr<Subscriber<OptionChoice>> options_;
  std::unique_ptr<Subscriber<MotorCommand>> exploration_;
  std::unique_ptr<Subscriber<SensorSample>> sensors_;
};

}  // namespace direx::player

#endif  // DIREX_SERVICES_PLAYER_PLAYER_COMPONENT_H_
