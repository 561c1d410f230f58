#pragma once
// The live view's page (web/, bundled by musel_view_bundle), embedded in the binary by
// cmake/embed_assets.cmake: index.html at "/", app.js and app.css, with their content types.
#include <span>

#include "musel/dcm/http_view.hpp"

namespace musel {
std::span<const http_asset> view_assets();
}  // namespace musel
