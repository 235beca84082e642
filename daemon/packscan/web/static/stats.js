// Trend and histogram of the void ratio with the limit drawn (uPlot, installed by make from npm).
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("chart-data").textContent);
  if (!data || typeof uPlot === "undefined") { return; }
  const limitLine = (u, value) => {
    if (value === null) { return; }
    const y = u.valToPos(value, "y", true);
    const ctx = u.ctx;
    ctx.save(); ctx.strokeStyle = "#b3261e"; ctx.lineWidth = 2; ctx.setLineDash([6, 4]);
    ctx.beginPath(); ctx.moveTo(u.bbox.left, y); ctx.lineTo(u.bbox.left + u.bbox.width, y); ctx.stroke();
    ctx.fillStyle = "#b3261e"; ctx.fillText("limit " + value + " %", u.bbox.left + u.bbox.width - 90, y - 6); ctx.restore();
  };
  const t = data.trend;
  new uPlot({
    title: "void ratio over time (%)", width: 620, height: 300,
    series: [{}, { label: "mean", stroke: "#1f5fa8" }, { label: "low", stroke: "#9bb7d8" }, { label: "high", stroke: "#9bb7d8" }],
    scales: { y: { range: (u, lo, hi) => [Math.min(lo, data.limit ?? lo) - 1, Math.max(hi, data.limit ?? hi) + 1] } },
    hooks: { draw: [(u) => limitLine(u, data.limit)] },
  }, [t.t, t.mean, t.low, t.high], document.getElementById("trend"));
  const h = data.histogram;
  if (!h.edges.length) { return; }
  const centres = h.counts.map((_, i) => (h.edges[i] + h.edges[i + 1]) / 2);
  const vertical = (u) => {
    if (h.limit === null) { return; }
    const x = u.valToPos(h.limit, "x", true);
    const ctx = u.ctx;
    ctx.save(); ctx.strokeStyle = "#b3261e"; ctx.lineWidth = 2; ctx.setLineDash([6, 4]);
    ctx.beginPath(); ctx.moveTo(x, u.bbox.top); ctx.lineTo(x, u.bbox.top + u.bbox.height); ctx.stroke();
    ctx.fillStyle = "#b3261e"; ctx.fillText("limit " + h.limit + " %", x + 4, u.bbox.top + 12); ctx.restore();
  };
  new uPlot({
    title: "void ratio histogram (parts per bin)", width: 460, height: 300,
    scales: { x: { time: false } },
    series: [{ label: "void ratio %" }, { label: "parts", stroke: "#1f5fa8", fill: "#1f5fa855", paths: uPlot.paths.bars({ size: [0.95, 100] }) }],
    hooks: { draw: [vertical] },
  }, [centres, h.counts], document.getElementById("histogram"));
})();
