// direx-sim: the robot models as a DDS service (sim_server/runner.h has the
// topics and the lock-step / free-running semantics).
#include "sim_server/runner.h"

int main(int argc, char** argv) {
  return direx::run_component_service(direx::sim::SimKind(), argc, argv);
}
