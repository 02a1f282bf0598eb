// Child processes for multi-process tests.
#pragma once

#include <string>

#include "services/runtime/process.h"

namespace direx::testing {

using direx::Process;

// Path of a direx binary in the build tree (DIREX_BIN_DIR is set by CTest).
std::string binary(const std::string& name);

// Runs `fastdds shm clean` (removes shared-memory leftovers of killed participants).
void clean_shared_memory();

}  // namespace direx::testing
