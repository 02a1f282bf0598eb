// direx-controller: the homeokinetic controller component
// (services/controller/controller_component.h) as a DDS service.
#include "services/controller/controller_component.h"

int main(int argc, char** argv) {
  return direx::run_component_service(direx::controller::ControllerKind(), argc, argv);
}
