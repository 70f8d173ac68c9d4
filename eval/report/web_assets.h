// The report and study pages compiled into llanim: the esbuild bundle of web/src (three.js, its
// BVHLoader, the player, charts and page logic) and the page templates, generated at build time
// by cmake/bundle_web.cmake.
#pragma once

#include <string>

namespace llanim::eval::report {

bool web_pages_built();            // false when the build had no web/node_modules (npm)
const std::string& web_bundle_js(); // llanim-web.js: window.LlanimWeb
const std::string& report_html();  // index.html of `llanim report`
const std::string& study_html();   // index.html of `llanim study-page`
const std::string& style_css();    // style.css of both

}  // namespace llanim::eval::report
