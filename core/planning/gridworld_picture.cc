#include "core/planning/gridworld_picture.h"

#include <algorithm>
#include <array>
#include <utility>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/util/escape.h"

namespace opportune::planning {
namespace {

constexpr int kCell = 80;
constexpr int kMargin = 40;
constexpr std::array<const char*, 6> kRegionColours = {"#c0392b", "#8e44ad", "#d35400",
                                                       "#16a085", "#2c3e50", "#7f8c8d"};

// Unit offsets on the page (y grows downwards) of north, east, south, west.
constexpr std::array<std::pair<int, int>, 4> kPageOffsets = {
    {{0, -1}, {1, 0}, {0, 1}, {-1, 0}}};

int PageX(int x) { return kMargin + x * kCell; }

struct Page {
  int height;
  int Y(int y) const { return kMargin + (height - 1 - y) * kCell; }
};

std::string Arrow(const Page& page, mdp::Cell c, size_t direction, double from, double to,
                  const char* colour, double width, const char* marker) {
  const auto [dx, dy] = kPageOffsets[direction];
  const double cx = PageX(c.x) + kCell / 2.0;
  const double cy = page.Y(c.y) + kCell / 2.0;
  return absl::StrFormat(R"(<line x1="%.1f" y1="%.1f" x2="%.1f" y2="%.1f" stroke="%s" )"
                         "stroke-width=\"%.1f\" marker-end=\"url(#%s)\"/>\n",
                         cx + dx * from * kCell, cy + dy * from * kCell,
                         cx + dx * to * kCell, cy + dy * to * kCell, colour, width,
                         marker);
}

}  // namespace

absl::StatusOr<std::string> GridworldSvg(const mdp::GridworldSpec& spec,
                                         const PictureOptions& options) {
  absl::StatusOr<mdp::Mdp> model = mdp::BuildGridworld(spec);  // validates the spec
  if (!model.ok()) return model.status();
  const Page page{spec.height};
  const int width = std::max(2 * kMargin + spec.width * kCell, 560);
  const int height = 2 * kMargin + spec.height * kCell + (options.plan ? 44 : 0);
  std::string svg = absl::StrFormat(
      R"(<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" )"
      "viewBox=\"0 0 %d %d\" font-family=\"sans-serif\">\n"
      "<defs>\n"
      R"(<marker id="push" markerWidth="6" markerHeight="6" refX="5" refY="3" )"
      "orient=\"auto\"><path d=\"M0,0 L6,3 L0,6 z\" fill=\"#27ae60\"/></marker>\n"
      R"(<marker id="act" markerWidth="5" markerHeight="5" refX="4" refY="2.5" )"
      "orient=\"auto\"><path d=\"M0,0 L5,2.5 L0,5 z\" fill=\"#2471a3\"/></marker>\n"
      "</defs>\n<rect width=\"100%%\" height=\"100%%\" fill=\"white\"/>\n",
      width, height, width, height);
  if (!options.title.empty()) {
    absl::StrAppend(&svg, R"(<text x=")", kMargin, R"(" y="24" font-size="16">)",
                    EscapeXml(options.title), "</text>\n");
  }
  // Cells, obstacles, coordinates.
  std::vector<bool> blocked(size_t(spec.width) * size_t(spec.height));
  for (mdp::Cell o : spec.obstacles) blocked[size_t(o.y) * spec.width + o.x] = true;
  for (int y = 0; y < spec.height; ++y) {
    for (int x = 0; x < spec.width; ++x) {
      const bool obstacle = blocked[size_t(y) * spec.width + x];
      absl::StrAppend(&svg, R"(<rect class=")", obstacle ? "obstacle" : "cell",
                      R"(" x=")", PageX(x), "\" y=\"", page.Y(y), "\" width=\"", kCell,
                      R"(" height=")", kCell, R"(" fill=")",
                      obstacle ? "black" : "#fdfefe", "\" stroke=\"#95a5a6\"/>\n");
    }
    absl::StrAppend(&svg, R"(<text x=")", kMargin - 22, R"(" y=")",
                    page.Y(y) + kCell / 2 + 5, R"(" font-size="12" fill="#7f8c8d">y=)", y,
                    "</text>\n");
  }
  for (int x = 0; x < spec.width; ++x) {
    absl::StrAppend(&svg, R"(<text x=")", PageX(x) + kCell / 2 - 10, R"(" y=")",
                    kMargin + spec.height * kCell + 16,
                    R"(" font-size="12" fill="#7f8c8d">x=)", x, "</text>\n");
  }
  // Stochastic cells: green arrows along their pushes.
  for (const mdp::StochasticCell& sc : spec.stochastic) {
    for (const mdp::Push& p : sc.pushes) {
      absl::StrAppend(&svg, R"(<g class="push">)",
                      Arrow(page, sc.cell, static_cast<size_t>(p.direction), 0.3, 0.47,
                            "#27ae60", 2.5, "push"),
                      "</g>\n");
    }
  }
  // Regions: letters in the top-left corner, one colour each.
  std::vector<int> letters_in_cell(blocked.size(), 0);
  for (size_t r = 0; r < spec.regions.size(); ++r) {
    for (mdp::Cell c : spec.regions[r].cells) {
      int& k = letters_in_cell[size_t(c.y) * spec.width + c.x];
      absl::StrAppend(&svg, R"(<text class="region" x=")", PageX(c.x) + 6 + 16 * k,
                      R"(" y=")", page.Y(c.y) + 20,
                      R"(" font-size="18" font-weight="bold" )"
                      R"(fill=")",
                      kRegionColours[r % kRegionColours.size()], "\">",
                      EscapeXml(absl::AsciiStrToUpper(spec.regions[r].name)),
                      "</text>\n");
      ++k;
    }
  }
  for (const mdp::GridStart& s : spec.starts) {
    absl::StrAppend(&svg, R"(<circle class="start" cx=")", PageX(s.cell.x) + kCell / 2,
                    R"(" cy=")", page.Y(s.cell.y) + kCell / 2, R"(" r=")", kCell / 2 - 6,
                    "\" fill=\"none\" stroke=\"#f1c40f\" stroke-width=\"3\"/>\n");
  }
  // Decisions of the executor for a fresh start in each cell.
  if (options.plan != nullptr) {
    const Plan& plan = *options.plan;
    if (spec.battery_capacity >= 0 &&
        (options.battery < 0 || options.battery > spec.battery_capacity)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "battery level ", options.battery, " is outside 0..", spec.battery_capacity));
    }
    for (int y = 0; y < spec.height; ++y) {
      for (int x = 0; x < spec.width; ++x) {
        if (blocked[size_t(y) * spec.width + x]) continue;
        std::vector<int32_t> values = {x, y};
        if (spec.battery_capacity >= 0) values.push_back(options.battery);
        absl::StatusOr<mdp::StateIndex> s = plan.model().FindState(values);
        if (!s.ok()) return s.status();
        Executor executor(options.plan, options.mode);
        absl::StatusOr<Decision> d = executor.Start(*s);
        if (!d.ok()) return d.status();
        const char* initial = d->rule == Rule::kSasi         ? "S"
                              : d->rule == Rule::kSpi        ? "P"
                              : d->rule == Rule::kAlmostSure ? "A"
                                                             : "-";
        absl::StrAppend(&svg, R"(<g class="decision" data-cell=")", x, ",", y,
                        R"(" data-action=")", EscapeXml(d->action), R"(" data-rule=")",
                        RuleName(d->rule), "\">");
        for (mdp::Direction dir : mdp::kDirections) {
          if (d->action == mdp::DirectionName(dir)) {
            absl::StrAppend(&svg, Arrow(page, mdp::Cell{x, y}, static_cast<size_t>(dir),
                                        -0.05, 0.22, "#2471a3", 4, "act"));
          }
        }
        absl::StrAppend(&svg, R"(<text x=")", PageX(x) + kCell - 16, R"(" y=")",
                        page.Y(y) + kCell - 8, R"(" font-size="13" fill="#2471a3">)",
                        initial, "</text></g>\n");
      }
    }
    absl::StrAppend(&svg, R"(<text x=")", kMargin, R"(" y=")", height - 24,
                    R"(" font-size="12" fill="#2471a3">blue: the executor's action )"
                    "from each cell with ",
                    options.battery, " units, nothing visited yet</text>\n");
    absl::StrAppend(
        &svg, "<text x=\"", kMargin, "\" y=\"", height - 8,
        R"(" font-size="12" fill="#2471a3">S = SASI, P = SPI, A = )"
        "almost-sure fallback, - = no winning action; green: pushes</text>\n");
  }
  svg += "</svg>\n";
  return svg;
}

}  // namespace opportune::planning
