// The run report's zoomable time series (outputs/interactive.py writes LINKEDFTC_SERIES before it).
// Plain canvas drawing, no library, no request.  window.linkedftcSeries: view(), setView(a, b),
// readAt(t) for a reader's console and for the browser test.
(() => {
  "use strict";
  const D = LINKEDFTC_SERIES;
  const root = document.getElementById("ts");
  const read = root.querySelector(".ts-read");
  const f32 = (s) => new Float32Array(Uint8Array.from(atob(s), (c) => c.charCodeAt(0)).buffer);
  const i16 = (s) => new Int16Array(Uint8Array.from(atob(s), (c) => c.charCodeAt(0)).buffer);
  const T0 = f32(D.t0), T1 = f32(D.t1), N = T0.length, END = Math.max(D.duration, T1[N - 1]);
  const decode = (q, a, span) => Float64Array.from(q, (v) => (v === -32768 ? NaN : a + ((v + 32767) / 65534) * span));
  const panels = D.panels.map((p) => ({
    ...p,
    series: p.series.map((s) => ({ ...s, lo: decode(i16(s.lo), s.a, s.span), hi: decode(i16(s.hi), s.a, s.span) })),
  }));
  const H = 190, PAD = { l: 62, r: 24, t: 20, b: 24 };
  let x0 = 0, x1 = END, cursor = null;
  const canvases = panels.map((p) => {
    const c = document.createElement("canvas");
    c.className = "ts-panel";
    c.setAttribute("aria-label", p.title);
    root.appendChild(c);
    return c;
  });

  // the buckets whose time span meets [a, b]
  function range(a, b) {
    let lo = 0, hi = N - 1;
    while (lo < hi) { const m = (lo + hi) >> 1; if (T1[m] < a) lo = m + 1; else hi = m; }
    const first = lo;
    lo = first; hi = N - 1;
    while (lo < hi) { const m = (lo + hi + 1) >> 1; if (T0[m] > b) hi = m - 1; else lo = m; }
    return [first, Math.max(first, lo)];
  }

  function ticks(a, b, n) {
    const raw = (b - a) / n, mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((k) => k * mag).find((s) => s >= raw) || 10 * mag;
    const out = [];
    for (let v = Math.ceil(a / step) * step; v <= b + 1e-9 * step; v += step) out.push(Math.abs(v) < 1e-12 * step ? 0 : v);
    return out;
  }

  const fmt = (v) => (v === 0 ? "0" : Math.abs(v) >= 1e4 || Math.abs(v) < 1e-3 ? v.toExponential(2) : +v.toPrecision(4) + "");

  function draw() {
    const dpr = window.devicePixelRatio || 1, W = root.clientWidth;
    const [i0, i1] = range(x0, x1);
    const X = (t) => PAD.l + ((t - x0) / (x1 - x0)) * (W - PAD.l - PAD.r);
    panels.forEach((p, k) => {
      const c = canvases[k];
      c.width = W * dpr; c.height = H * dpr; c.style.width = W + "px"; c.style.height = H + "px";
      const g = c.getContext("2d");
      g.setTransform(dpr, 0, 0, dpr, 0, 0);
      g.clearRect(0, 0, W, H);
      let lo = Infinity, hi = -Infinity;
      for (const s of p.series) for (let i = i0; i <= i1; i++) {
        if (s.lo[i] < lo) lo = s.lo[i];
        if (s.hi[i] > hi) hi = s.hi[i];
      }
      for (const h of p.hlines) if (h.y >= lo - 0.5 * (hi - lo) && h.y <= hi + 0.5 * (hi - lo)) { lo = Math.min(lo, h.y); hi = Math.max(hi, h.y); }
      if (!isFinite(lo)) { lo = 0; hi = 1; }
      if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { lo -= 0.5; hi += 0.5; }
      const m = 0.06 * (hi - lo); lo -= m; hi += m;
      const Y = (v) => PAD.t + ((hi - v) / (hi - lo)) * (H - PAD.t - PAD.b);
      g.font = "11px system-ui, sans-serif"; g.strokeStyle = "#dde1e6"; g.fillStyle = "#5a6470"; g.lineWidth = 1;
      g.textAlign = "right"; g.textBaseline = "middle";
      for (const v of ticks(lo, hi, 4)) { g.beginPath(); g.moveTo(PAD.l, Y(v)); g.lineTo(W - PAD.r, Y(v)); g.stroke(); g.fillText(fmt(v), PAD.l - 4, Y(v)); }
      g.textAlign = "center"; g.textBaseline = "top";
      for (const v of ticks(x0, x1, 8)) { g.beginPath(); g.moveTo(X(v), PAD.t); g.lineTo(X(v), H - PAD.b); g.stroke(); g.fillText(fmt(v) + (k === panels.length - 1 ? " s" : ""), X(v), H - PAD.b + 3); }
      g.save(); g.beginPath(); g.rect(PAD.l, PAD.t, W - PAD.l - PAD.r, H - PAD.t - PAD.b); g.clip();
      g.setLineDash([4, 3]); g.strokeStyle = "#b3261e";
      for (const mk of D.marks) { g.beginPath(); g.moveTo(X(mk.t), PAD.t); g.lineTo(X(mk.t), H - PAD.b); g.stroke(); }
      for (const h of p.hlines) { g.beginPath(); g.moveTo(PAD.l, Y(h.y)); g.lineTo(W - PAD.r, Y(h.y)); g.stroke(); }
      g.setLineDash([]);
      for (const s of p.series) {
        g.strokeStyle = s.colour; g.fillStyle = s.colour; g.lineWidth = 1.2;
        for (const edge of [s.hi, s.lo]) {
          g.beginPath();
          let open = false;
          for (let i = i0; i <= i1; i++) {
            const v = edge[i];
            if (!isFinite(v)) { open = false; continue; }
            const xa = X(T0[i]), xb = X(T1[i]), y = Y(v);
            if (!open) { g.moveTo(xa, y); open = true; } else g.lineTo(xa, y);
            if (xb > xa + 0.5) g.lineTo(xb, y);
          }
          g.stroke();
        }
        g.globalAlpha = 0.25;
        for (let i = i0; i <= i1; i++) {
          if (!(s.hi[i] > s.lo[i])) continue;
          const xa = X(T0[i]), xb = Math.max(X(T1[i]), xa + 1);
          g.fillRect(xa, Y(s.hi[i]), xb - xa, Y(s.lo[i]) - Y(s.hi[i]));
        }
        g.globalAlpha = 1;
      }
      if (cursor !== null && cursor >= x0 && cursor <= x1) {
        g.strokeStyle = "#1d232a"; g.lineWidth = 0.8; g.beginPath(); g.moveTo(X(cursor), PAD.t); g.lineTo(X(cursor), H - PAD.b); g.stroke();
      }
      g.restore();
      g.strokeStyle = "#8a939c"; g.strokeRect(PAD.l, PAD.t, W - PAD.l - PAD.r, H - PAD.t - PAD.b);
      g.textAlign = "left"; g.textBaseline = "alphabetic"; g.fillStyle = "#1d232a"; g.font = "600 12px system-ui, sans-serif";
      let x = PAD.l; const title = p.title + (p.unit ? " [" + p.unit + "]" : "");
      g.fillText(title, x, 14); x += g.measureText(title).width + 14;
      g.font = "12px system-ui, sans-serif";
      for (const s of p.series) { g.fillStyle = s.colour; g.fillRect(x, 6, 14, 3); x += 18; g.fillStyle = "#1d232a"; g.fillText(s.label, x, 14); x += g.measureText(s.label).width + 12; }
      for (const h of p.hlines) { const t = "- - " + h.label + " " + fmt(h.y); g.fillStyle = "#b3261e"; g.fillText(t, x, 14); x += g.measureText(t).width + 12; }
    });
  }

  // each series' value in the bucket holding t: "v" or "min … max"
  function readAt(t) {
    const [i] = range(t, t);
    const parts = panels.flatMap((p) => p.series.map((s) => {
      const a = s.lo[i], b = s.hi[i], u = p.unit ? " " + p.unit : "";
      if (!isFinite(a)) return s.name + " -";
      return s.name + " " + (b - a > 1e-12 * Math.max(1, Math.abs(b)) ? fmt(a) + " … " + fmt(b) : fmt(a)) + u;
    }));
    const span = T1[i] > T0[i] ? "t = " + fmt(T0[i]) + "–" + fmt(T1[i]) + " s" : "t = " + fmt(T0[i]) + " s";
    return span + ": " + parts.join(" · ");
  }

  function setView(a, b) {
    const minW = Math.max(1e-9, 4 * (T1[N - 1] - T0[0]) / Math.max(1, D.rows));
    let w = Math.min(END, Math.max(minW, b - a));
    a = Math.max(0, Math.min(a, END - w));
    x0 = a; x1 = a + w;
    draw();
  }

  const tAt = (c, clientX) => {
    const r = c.getBoundingClientRect();
    return x0 + ((clientX - r.left - PAD.l) / (r.width - PAD.l - PAD.r)) * (x1 - x0);
  };
  let drag = null;
  canvases.forEach((c) => {
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      const t = tAt(c, e.clientX), k = Math.pow(1.0015, e.deltaY);
      setView(t - (t - x0) * k, t + (x1 - t) * k);
    }, { passive: false });
    c.addEventListener("mousedown", (e) => { drag = { x: e.clientX, a: x0, b: x1, c }; });
    c.addEventListener("dblclick", () => setView(0, END));
    c.addEventListener("mousemove", (e) => {
      cursor = tAt(c, e.clientX);
      if (drag) {
        const dt = ((drag.x - e.clientX) / (c.getBoundingClientRect().width - PAD.l - PAD.r)) * (drag.b - drag.a);
        setView(drag.a + dt, drag.b + dt);
      } else draw();
      read.textContent = readAt(Math.min(END, Math.max(0, cursor)));
    });
    c.addEventListener("mouseleave", () => { cursor = null; draw(); });
  });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("resize", draw);
  root.querySelectorAll("button").forEach((b) => b.addEventListener("click", () => {
    if (b.dataset.t === "") setView(0, END); else setView(Math.max(0, +b.dataset.t - 2), Math.min(END, +b.dataset.t + 12));
  }));
  window.linkedftcSeries = { view: () => [x0, x1], setView, readAt, panels: panels.length };
  draw();
})();
