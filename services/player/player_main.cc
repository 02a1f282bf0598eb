// direx-player: the primitive player component (services/player/player_component.h)
// as a DDS service.
#include "services/player/player_component.h"

int main(int argc, char** argv) {
  return direx::run_component_service(direx::player::PlayerKind(), argc, argv);
}
