// The times the trainer and the player must agree on (docs/primitives.md): the
// control period and the tick at which the trainer trains and the player's tour
// starts. One definition, so that the two never drift apart.
#pragma once

#include "direx/idl/experiment.pb.h"

namespace direx::trainer {

inline double ControlDtS(const ExperimentSpec& spec) {
  return spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
}

// trainer.train_at_s, 0 = 600 s.
inline double TrainAtS(const ExperimentSpec& spec) {
  return spec.trainer().train_at_s() > 0 ? spec.trainer().train_at_s() : 600.0;
}

}  // namespace direx::trainer
