// ControllerConfig (idl/controller_config.proto) -> library parameters. Unset fields keep
// the defaults of homeokinesis.h; the result is validated, so a bad value throws
// std::invalid_argument naming the parameter.
#ifndef DIREX_SERVICES_CONTROLLER_CONTROLLER_CONFIG_H_
#define DIREX_SERVICES_CONTROLLER_CONTROLLER_CONFIG_H_

#include <cstdint>

#include "direx/idl/controller_config.pb.h"
#include "services/controller/homeokinesis.h"
#include "services/controller/motor_noise.h"
#include "services/controller/sensor_noise.h"

namespace direx::controller {

// Sizes, control period and seed come from the robot and the run, not from the config.
Params ParamsFromConfig(const direx::ControllerConfig& config, int num_sensors, int num_motors,
                        double control_dt, std::uint64_t seed);

SensorNoiseParams NoiseFromConfig(const direx::ControllerConfig& config, std::uint64_t seed);

// controller.motor_noise -> MotorNoiseParams; validated for num_motors (a `mean` needs one
// value per motor). Throws std::invalid_argument naming "controller.motor_noise".
MotorNoiseParams MotorNoiseFromConfig(const direx::ControllerConfig& config, int num_motors,
                                      std::uint64_t seed);

}  // namespace direx::controller

#endif  // DIREX_SERVICES_CONTROLLER_CONTROLLER_CONFIG_H_
