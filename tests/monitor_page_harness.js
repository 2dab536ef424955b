// Runs the monitor page's script under node with just enough DOM for it, against a live monitor.
// usage: node monitor_page_harness.js PAGE.html http://127.0.0.1:PORT
// Prints one JSON line per car after the first poll: what the page drew. No browser is needed.
"use strict";
const fs = require("fs");
const vm = require("vm");
const [page, base] = process.argv.slice(2);
const script = fs.readFileSync(page, "utf8").split("<script>")[1].split("</script>")[0];

class Element {
  constructor(tag) { this.tag = tag; this.children = []; this.attrs = {}; this.dataset = {}; this.textContent = "";
                     this.classes = new Set(); this.calls = 0; }
  setAttribute(k, v) { this.attrs[k] = v; if (k === "width" || k === "height") this[k] = Number(v); }
  append(...kids) { this.children.push(...kids); }
  replaceChildren() { this.children = []; }
  get classList() { return {toggle: (c, on) => on ? this.classes.add(c) : this.classes.delete(c)}; }
  getContext() {  // a 2D context that counts what is drawn
    const self = this;
    return new Proxy({}, {get: (_, name) => typeof name === "string" && /^[a-z]/.test(name) && !name.endsWith("Style")
      ? (...args) => { if (args.some(a => typeof a === "number" && !Number.isFinite(a))) throw new Error(`${name}: non-finite`);
                       self.calls++; }
      : undefined, set: () => true});
  }
}
const map = new Element("canvas");
map.setAttribute("width", 900); map.setAttribute("height", 700);
const ids = {status: new Element("span"), allstop: new Element("div"), cars: new Element("div"), map,
             positions: new Element("ul")};
const head = new Element("tr"), body = new Element("tbody");
const document = {
  createElement: tag => new Element(tag),
  getElementById: id => ids[id],
  querySelector: sel => ({"#overview thead tr": head, "#overview tbody": body})[sel],
};
let polls = 0;
const context = {
  document, console, Math, Number, Object, JSON, encodeURIComponent,
  fetch: (path, options) => fetch(base + path, options),
  setTimeout: () => {  // the first poll has rendered: report and stop
    polls++;
    for (const card of ids.cars.children) {
      const [title, info, scan, , view, , trend] = card.children;
      console.log(JSON.stringify({car: title.textContent, info: info.textContent, points: scan.dataset.points,
        bins: view.dataset.bins, drawn: {scan: scan.calls, view: view.calls, trend: trend.calls},
        buttons: card.children.filter(c => c.tag === "button").map(c => c.textContent),
        shown: !card.classes.has("unselected"), map: map.calls,
        position: (ids.positions.children.find(li => li.attrs["data-car"] === title.textContent) || {attrs: {}}).attrs,
        rows: body.children.length, status: ids.status.textContent}));
    }
  },
};
vm.runInNewContext(script, context);
