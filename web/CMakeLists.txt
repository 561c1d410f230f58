# The live view's page (docs/live-view.md): npm installs the pinned packages of
# package-lock.json into the build tree, esbuild bundles src/ into exactly index.html, app.js
# and app.css in MUSEL_VIEW_DIR, which the DCM's embed step turns into musel::view_assets().
# Needs Node.js with npm (scripts/setup.sh installs nodejs) and the npm registry at build time;
# the built files need no network.
find_program(MUSEL_NODE node)
find_program(MUSEL_NPM npm)
if(NOT MUSEL_NODE OR NOT MUSEL_NPM)
  message(FATAL_ERROR "The live view (web/) needs Node.js and npm to bundle the page: install "
                      "them (Debian: apt-get install nodejs, or scripts/setup.sh)")
endif()

set(MUSEL_VIEW_DIR ${CMAKE_CURRENT_BINARY_DIR}/dist CACHE INTERNAL
    "Where musel_view_bundle writes index.html, app.js and app.css")
set(MUSEL_VIEW_DIR ${MUSEL_VIEW_DIR} PARENT_SCOPE)
# Where npm ci puts node_modules (also used by the browser tests for playwright-core).
set(MUSEL_VIEW_NODE_MODULES ${CMAKE_CURRENT_BINARY_DIR}/npm/node_modules CACHE INTERNAL
    "node_modules of the live view's build")

set(npm_dir ${CMAKE_CURRENT_BINARY_DIR}/npm)
set(npm_stamp ${npm_dir}/npm-ci.stamp)
file(MAKE_DIRECTORY ${npm_dir})
# npm ci in a copy of package.json + lockfile, so the source tree stays clean and several build
# trees do not race on one web/node_modules. --ignore-scripts: no install script needs to run
# (esbuild's binary comes from its platform package).
add_custom_command(
  OUTPUT ${npm_stamp}
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/package.json
          ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json ${npm_dir}
  COMMAND ${MUSEL_NPM} ci --ignore-scripts --no-audit --no-fund --loglevel=error
  COMMAND ${CMAKE_COMMAND} -E touch ${npm_stamp}
  WORKING_DIRECTORY ${npm_dir}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
  COMMENT "npm ci for the live view (web/package-lock.json)"
  VERBATIM)

file(GLOB view_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*)
set(view_outputs ${MUSEL_VIEW_DIR}/index.html ${MUSEL_VIEW_DIR}/app.js ${MUSEL_VIEW_DIR}/app.css)
add_custom_command(
  OUTPUT ${view_outputs}
  COMMAND ${MUSEL_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/build.mjs --modules ${npm_dir}/node_modules
          --out ${MUSEL_VIEW_DIR}
  DEPENDS ${npm_stamp} ${CMAKE_CURRENT_SOURCE_DIR}/build.mjs ${view_sources}
  COMMENT "Bundling the live view into ${MUSEL_VIEW_DIR}"
  VERBATIM)
add_custom_target(musel_view_bundle ALL DEPENDS ${view_outputs})
