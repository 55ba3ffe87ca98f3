// Runs the report's pure label-layout function (between LAYOUT-BEGIN and
// LAYOUT-END in report.js) in node and checks that the labels it places
// never overlap each other or the reserved readout box.
// Usage: node layout-test.js path/to/report.js
'use strict';
const fs = require('fs');
const src = fs.readFileSync(process.argv[2], 'utf8');
const m = src.match(/\/\/ LAYOUT-BEGIN[^\n]*\n([\s\S]*?)\/\/ LAYOUT-END/);
if (!m) { console.log('layout-test: FAIL: no LAYOUT-BEGIN/END block'); process.exit(1); }
const layoutLabels = new Function(m[1] + '\nreturn layoutLabels;')();
function rect(b) { return { x0: b.x - b.w / 2, y0: b.y - b.h, x1: b.x + b.w / 2, y1: b.y + 3 }; }
function overlap(a, b) { return a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1; }
const readout = { x0: 4, y0: 0, x1: 300, y1: 24 };
const cases = [
  // push and reaction at the same hip point, just under the readout
  [{ x: 200, y: 40, w: 120, h: 15 }, { x: 210, y: 40, w: 300, h: 15 }],
  // three labels at one place in the middle
  [{ x: 600, y: 200, w: 100, h: 15 }, { x: 600, y: 200, w: 100, h: 15 }, { x: 600, y: 200, w: 100, h: 15 }],
  // one label inside the readout
  [{ x: 100, y: 15, w: 80, h: 15 }],
];
let bad = 0;
cases.forEach((boxes, c) => {
  const out = layoutLabels(boxes, [readout], 26);
  const rs = out.map(rect);
  rs.forEach((r, i) => {
    if (overlap(r, readout)) { console.log(`layout-test: FAIL: case ${c} label ${i} overlaps the readout`); bad++; }
    for (let j = 0; j < i; j++) if (overlap(r, rs[j])) { console.log(`layout-test: FAIL: case ${c} labels ${j} and ${i} overlap`); bad++; }
    if (out[i].x !== boxes[i].x) { console.log(`layout-test: FAIL: case ${c} label ${i} moved sideways`); bad++; }
  });
});
if (bad) process.exit(1);
console.log('layout-test: ok');
