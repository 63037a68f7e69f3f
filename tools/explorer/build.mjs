// Builds the leaf explorer's page into python/phyllo/serve/static, which the
// Python package serves (`phyllo serve`): explorer.js (src/main.js with uPlot,
// bundled and minified by esbuild), explorer.css (uPlot's styles and the page's),
// index.html, and uPlot's licence. `node build.mjs --check` builds into a
// temporary directory and fails if the committed files differ from it.

import { build } from "esbuild";
import { copyFileSync, mkdtempSync, readFileSync, readdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const target = join(here, "..", "..", "python", "phyllo", "serve", "static");
const check = process.argv.includes("--check");
const out = check ? mkdtempSync(join(tmpdir(), "explorer-")) : target;

const banner =
  "/* phyllo leaf explorer: built from tools/explorer (npm run build); " +
  "includes uPlot (MIT, uPlot.LICENSE.txt) */";

await build({
  entryPoints: [join(here, "src", "main.js")],
  bundle: true,
  minify: true,
  format: "esm",
  target: ["es2020"],
  legalComments: "none",
  banner: { js: banner },
  outfile: join(out, "explorer.js"),
  logLevel: "warning",
});
await build({
  entryPoints: [join(here, "src", "style.css")],
  bundle: true,
  minify: true,
  banner: { css: banner },
  outfile: join(out, "explorer.css"),
  logLevel: "warning",
});
copyFileSync(join(here, "src", "index.html"), join(out, "index.html"));
copyFileSync(join(here, "node_modules", "uplot", "LICENSE"), join(out, "uPlot.LICENSE.txt"));

if (check) {
  const built = readdirSync(out).sort();
  const committed = readdirSync(target).sort();
  const differ = built.filter(
    (f) => !committed.includes(f) || !readFileSync(join(out, f)).equals(readFileSync(join(target, f))),
  );
  const extra = committed.filter((f) => !built.includes(f));
  rmSync(out, { recursive: true });
  if (differ.length || extra.length) {
    console.error(`explorer: python/phyllo/serve/static is not the build of tools/explorer (differ: ${[...differ, ...extra].join(", ")}); run npm run build`);
    process.exit(1);
  }
  console.log("explorer: python/phyllo/serve/static is the build of tools/explorer");
}
