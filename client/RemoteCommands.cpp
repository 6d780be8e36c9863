// Placeholder until the server issue lands the REST client commands.
#include "client/Commands.h"
#include "renderer/core/Error.h"

namespace lucent::cli {
int runSubmit(const RemoteArgs&, const std::string&, bool, const std::string&) { throw Error("not built yet"); }
int runStatus(const RemoteArgs&, const std::string&) { throw Error("not built yet"); }
int runCancel(const RemoteArgs&, const std::string&) { throw Error("not built yet"); }
int runJobs(const RemoteArgs&) { throw Error("not built yet"); }
}  // namespace lucent::cli
