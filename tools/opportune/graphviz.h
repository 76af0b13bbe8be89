// Renders DOT to SVG with Graphviz's `dot`, started directly (no shell: file names are
// passed as arguments, whatever quotes or `$(...)` they contain).
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_GRAPHVIZ_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_GRAPHVIZ_H_

#include <string>

#include "absl/status/status.h"

namespace opportune::cli {

// Runs `dot -Tsvg DOT_FILE -o SVG_FILE`, with `dot` found on PATH. FAILED_PRECONDITION
// when there is no `dot`, INTERNAL when it fails (with its exit status).
absl::Status RenderSvg(const std::string& dot_file, const std::string& svg_file);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_GRAPHVIZ_H_
