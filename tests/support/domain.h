// DDS domain ids for tests: one allocator, so that tests running in parallel
// (ctest -j, each test in its own process) never share a domain.
#pragma once

namespace direx::testing {

// A domain id in 1..101 that no other live test process holds: the first
// whose lock file (/tmp/direx-test-domains/<id>.lock) this process can lock.
// The same id for every call in a process; released when the process exits.
// Aborts if all are taken.
int unique_domain_id();

}  // namespace direx::testing
