// The live page: server-sent events update the state and the last part without a reload.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const num = (v, d, unit) => (v === null || v === undefined) ? "–" : v.toFixed(d) + (unit ? " " + unit : "");
  function showState(s) {
    $("mode").textContent = s.mode;
    $("mode").dataset.mode = s.mode;
    $("fault").textContent = s.running ? (s.fault || "none") : s.text;
    const v = s.verify || {};
    $("verify").textContent = v.state || "–";
    $("verify-age").textContent = (v.age_min === null || v.age_min === undefined) ? "" : v.age_min + " min ago";
    $("recipe").textContent = s.recipe || "–";
    $("rate").textContent = num(s.parts_per_min, 1);
    $("presented").textContent = (s.presented === undefined || s.presented === null) ? "–" : s.presented;
  }
  let held = false;  // "Hold": the operator looks at a part while the line goes on
  function showPart(p) {
    if (held) { return; }
    $("recipe").textContent = p.sku || "–";
    $("part").dataset.seq = p.seq;
    $("part-id").textContent = p.part_id + " (seq " + p.seq + ")";
    $("verdict").textContent = p.verdict;
    $("verdict").dataset.code = p.verdict_code;
    $("f-sku").textContent = p.sku || "–";
    $("f-dims").textContent = p.length === null ? "–" :
      num(p.length, 1) + " × " + num(p.width, 1) + " × " + num(p.height, 1) + " mm";
    $("f-vn").textContent = num(p.vn_cm3, 1, "cm³");
    $("f-void").textContent = num(p.void_ratio, 2, "%");
    $("f-limit").textContent = num(p.limit, 1, "%");
    $("f-u").textContent = num(p.uncertainty, 2, "%");
    const why = $("why");
    why.replaceChildren(...p.why.map((w) => { const li = document.createElement("li"); li.textContent = w; return li; }));
    for (const [what, id] of [["height", "height-img"], ["white", "white-img"]]) {
      if (p.pictures && p.pictures[what]) { $(id).src = "/live/" + p.seq + "/" + what + ".png"; }
      else { $(id).removeAttribute("src"); }
    }
    const teach = $("teach-seq");
    if (teach) { teach.value = p.seq; }
  }
  function connect() {
    const source = new EventSource("/events");
    source.addEventListener("state", (e) => showState(JSON.parse(e.data)));
    source.addEventListener("part", (e) => showPart(JSON.parse(e.data)));
    source.onerror = () => { $("mode").textContent = "NO LINK"; $("mode").dataset.mode = "NO LINK"; };
  }
  $("hold").addEventListener("click", () => {
    held = !held;
    $("hold").textContent = held ? "Show new parts" : "Hold this part";
    $("hold").setAttribute("aria-pressed", String(held));
  });
  connect();
})();
