// In-memory implementation of the direx Bus: every endpoint lives in this
// process, and a write delivers synchronously, on the writer's thread, to every
// matching reader. It keeps the semantics services rely on: typed bytes,
// latched history for late joiners (kLatched, kBulk, last sample per writer and
// key), and exclusive ownership (the strongest existing writer of a topic wins).
// Used by single-process tests and as the baseline for DDS overhead.
#pragma once

#include <memory>

#include "services/runtime/bus.h"

namespace direx {

std::unique_ptr<Bus> make_memory_bus();

}  // namespace direx
