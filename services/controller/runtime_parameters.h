// The controller's runtime parameters (idl/parameter.proto): field paths in
// ControllerConfig (idl/controller_config.proto) that a running controller
// changes on request, each checked against that field's range. Apart from
// controller_component.h so that clients (the live view bridge) name them
// without the controller's headers.
#ifndef DIREX_SERVICES_CONTROLLER_RUNTIME_PARAMETERS_H_
#define DIREX_SERVICES_CONTROLLER_RUNTIME_PARAMETERS_H_

namespace direx::controller {

inline constexpr const char* kRuntimeParameters[] = {"eps_c", "eps_a", "noise.strength"};

}  // namespace direx::controller

#endif  // DIREX_SERVICES_CONTROLLER_RUNTIME_PARAMETERS_H_
