// Line charts on a 2D canvas for the training curves: one chart per loss term, one line per run.
const palette = ['#2060c0', '#c04020', '#209040', '#8040b0', '#b08020', '#20a0a0', '#606060', '#d04090'];

export function colorOf(i) {
  return palette[i % palette.length];
}

// Line patterns of the sweeps a report overlays (the first solid), and the legend's sample of each.
const dashes = [[], [7, 4], [2, 3], [10, 3, 2, 3]];
const dashGlyphs = ['━━', '╍╍', '┅┅', '━┅'];
export function dashOf(i) {
  return dashes[i % dashes.length];
}
export function dashGlyph(i) {
  return dashGlyphs[i % dashGlyphs.length];
}

function niceNumber(x) {
  if (x === 0) return '0';
  const a = Math.abs(x);
  return a >= 1000 || a < 0.01 ? x.toExponential(1) : x.toPrecision(3);
}

// series: [{name, points: [[x, y], ...], color?, dash?}] (default: the palette's i-th colour,
// solid); a log y axis when every value is positive and they span more than a decade.
export function lineChart(canvas, title, series, xLabel = 'step') {
  const ctx = canvas.getContext('2d');
  const w = canvas.width, h = canvas.height, left = 56, right = 10, top = 22, bottom = 30;
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, w, h);
  ctx.fillStyle = '#222';
  ctx.font = '13px sans-serif';
  ctx.fillText(title, left, 15);
  const pts = series.flatMap((s) => s.points).filter(([x, y]) => Number.isFinite(x) && Number.isFinite(y));
  if (!pts.length) {
    ctx.fillText('no values', left, h / 2);
    return;
  }
  let [x0, x1] = [Math.min(...pts.map((p) => p[0])), Math.max(...pts.map((p) => p[0]))];
  let [y0, y1] = [Math.min(...pts.map((p) => p[1])), Math.max(...pts.map((p) => p[1]))];
  const log = y0 > 0 && y1 / y0 > 10;
  const fy = log ? Math.log10 : (v) => v;
  if (x1 === x0) x1 = x0 + 1;
  let [ly0, ly1] = [fy(y0), fy(y1)];
  if (ly1 === ly0) {
    ly0 -= 0.5;
    ly1 += 0.5;
  }
  const X = (x) => left + ((x - x0) / (x1 - x0)) * (w - left - right);
  const Y = (y) => top + (1 - (fy(y) - ly0) / (ly1 - ly0)) * (h - top - bottom);
  ctx.strokeStyle = '#999';
  ctx.lineWidth = 1;
  ctx.strokeRect(left, top, w - left - right, h - top - bottom);
  ctx.fillStyle = '#555';
  ctx.font = '11px sans-serif';
  for (let k = 0; k <= 4; k++) {
    const v = log ? Math.pow(10, ly0 + ((ly1 - ly0) * k) / 4) : ly0 + ((ly1 - ly0) * k) / 4;
    ctx.fillText(niceNumber(v), 2, Y(v) + 4);
  }
  ctx.fillText(String(x0), left, h - 16);
  ctx.fillText(String(x1), w - right - 30, h - 16);
  ctx.fillText(xLabel + (log ? ' (log y)' : ''), (w - left) / 2, h - 4);
  series.forEach((s, i) => {
    ctx.strokeStyle = s.color || colorOf(i);
    ctx.setLineDash(s.dash || []);
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    let first = true;
    for (const [x, y] of s.points) {
      if (!Number.isFinite(y) || (log && y <= 0)) continue;
      if (first) ctx.moveTo(X(x), Y(y));
      else ctx.lineTo(X(x), Y(y));
      first = false;
    }
    ctx.stroke();
  });
  ctx.setLineDash([]);
}
