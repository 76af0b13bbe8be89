import * as fs from "fs";
import * as path from "path";

// A file of the paper's running example, shipped with the package:
// "cleaning-robot.grid", "cleaning-robot.json", "po1.pref" or "po2.pref".
export function runningExample(name: "cleaning-robot.grid" | "cleaning-robot.json" | "po1.pref" | "po2.pref"): string {
  return fs.readFileSync(path.join(__dirname, "..", "data", name), "utf8");
}
