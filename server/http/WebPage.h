#pragma once
// The web preview page (web/index.html), embedded at build time.
#include <string_view>

namespace lucent::server {
std::string_view webPageHtml();
}
