// Placeholder until the core issue lands `lucent render` (replaced by the trace/render work).
#include "client/Commands.h"
#include "renderer/core/Error.h"

namespace lucent::cli {
int runRender(const RenderArgs&) { throw Error("lucent render is being built"); }
}  // namespace lucent::cli
