// teleopctl view's page: the daemon's subscribe stream (one line per window of cycles, each
// quantity as [min, max, last]) drawn with dygraphs, the min-max band around the last value so
// that a spike inside a window stays visible. Everything comes from the view's own server.
'use strict';

const HISTORY_S = 20;       // seconds of windows kept and drawn
const REDRAW_MS = 500;     // a loaded browser keeps up with the stream
const view = {
  t0: null, windows: [], joints: 0, count: 0, last: null, histogram: null,
  skipped: 0, viewDropped: 0, ringDropped: 0, allowSet: false, graphs: {}, lastStopFile: null,
};

// dygraphs' customBars take [low, middle, high]: the window's min, its last value, its max.
const band = (a) => (a == null || a[0] == null ? null : [a[0], a[2], a[1]]);
const perJoint = (name, j) => (w) => band(w[name] && w[name][j]);

function plotSpecs() {
  const specs = [
    { id: 'energy', title: 'Energy tank H and H_d', unit: 'J', labels: ['H', 'H_d'],
      series: [(w) => band(w.tank), (w) => band(w.desired_energy)] },
    { id: 'reclaim', title: 'Friction reclaimed and its bound (energy balance)', unit: 'J',
      labels: ['reclaimed', 'bound'], series: [(w) => band(w.reclaimed), (w) => band(w.reclaim_bound)] },
    { id: 'damper', title: 'Modulated damper power', unit: 'W', labels: ['damper power'],
      series: [(w) => band(w.damper_power)] },
    { id: 'scale', title: 'Torque scale and saturated torques per window', unit: '(ratio), count',
      labels: ['torque scale', 'saturated'],
      series: [(w) => band(w.torque_scale), (w) => [w.saturated, w.saturated, w.saturated]] },
  ];
  for (let j = 0; j < view.joints; ++j) {
    specs.push({ id: `pos${j}`, title: `Joint ${j}: master and slave position`, unit: 'm or rad',
      labels: ['master', 'slave'], series: [perJoint('master_position', j), perJoint('slave_position', j)] });
    specs.push({ id: `err${j}`, title: `Joint ${j}: position error (master - slave)`, unit: 'm or rad',
      labels: ['error'], series: [perJoint('position_error', j)] });
    specs.push({ id: `force${j}`, title: `Joint ${j}: master force and environment force`, unit: 'N or N·m',
      labels: ['master', 'environment'],
      series: [perJoint('master_force', j), perJoint('environment_force', j)] });
  }
  specs.push({ id: 'timing', title: 'Wake-up latency and compute time per window', unit: 'µs',
    labels: ['wake-up', 'compute'], series: [(w) => band(w.wakeup_us), (w) => band(w.compute_us)] });
  return specs;
}

function card(id, title) {
  const div = document.createElement('div');
  div.className = 'card';
  const h = document.createElement('h3');
  h.textContent = title;
  const legend = document.createElement('div');
  legend.className = 'legend';
  const plot = document.createElement('div');
  plot.className = 'plot';
  plot.id = `plot-${id}`;
  plot.dataset.rows = '0';
  plot.legend = legend;  // the legend above the plot, never over its lines
  div.append(h, legend, plot);
  document.getElementById('plots').append(div);
  return plot;
}

function buildPlots() {
  view.specs = plotSpecs();
  for (const s of view.specs) s.div = card(s.id, `${s.title} [${s.unit}]`);
  view.histDiv = card('histogram', 'Wake-up latency histogram since start [µs, count]');
}

function onWindow(w) {
  // A reconnected stream starts with what the view or the daemon still holds: only newer windows.
  if (view.last && w.t <= view.last.t) return;
  if (view.t0 === null) view.t0 = w.t;
  if (view.joints === 0) {
    view.joints = w.joints;
    buildPlots();
  }
  w.x = w.t - view.t0;
  view.windows.push(w);
  while (view.windows.length && view.windows[0].x < w.x - HISTORY_S) view.windows.shift();
  view.count += 1;
  view.last = w;
  view.skipped = w.skipped;
  view.ringDropped = w.ring_dropped;
}

function redraw() {
  if (!view.specs) return;
  for (const s of view.specs) {
    const data = view.windows.map((w) => [w.x, ...s.series.map((f) => f(w))]);
    if (data.length === 0) continue;
    const opts = { file: data };
    if (!view.graphs[s.id]) {
      view.graphs[s.id] = new Dygraph(s.div, data, {
        labels: ['t [s]', ...s.labels], customBars: true, legend: 'always', labelsDiv: s.div.legend, yRangePad: 6,
        xlabel: '', axisLabelFontSize: 11, drawPoints: false, connectSeparatedPoints: false,
        series: s.id === 'scale' ? { saturated: { axis: 'y2', stepPlot: true } } : undefined,
        axes: s.id === 'scale' ? { y2: { independentTicks: true } } : undefined,
      });
    } else {
      view.graphs[s.id].updateOptions(opts);
    }
    s.div.dataset.rows = String(data.length);
  }
  if (view.histogram && view.histogram.wakeup_us.length) {
    const data = view.histogram.wakeup_us.map(([us, n]) => [us, n]);
    if (!view.graphs.histogram) {
      view.graphs.histogram = new Dygraph(view.histDiv, data, {
        labels: ['µs', 'cycles'], stepPlot: true, fillGraph: true, logscale: true, legend: 'always',
        labelsDiv: view.histDiv.legend, axes: { x: { logscale: true } },
        axisLabelFontSize: 11,
      });
    } else {
      view.graphs.histogram.updateOptions({ file: data });
    }
    view.histDiv.dataset.rows = String(data.length);
  }
  // What the page shows, for a test to read back (tests/integration/view_browser.sh).
  const b = document.body.dataset;
  b.windows = String(view.count);
  if (view.last) {
    b.tankLast = String(view.last.tank[2]);
    b.reclaimedLast = String(view.last.reclaimed[2]);
    b.cycleLast = String(view.last.cycle[1]);
    b.stateLast = view.last.state;
  }
  statRow('stream skipped (daemon → view)', view.skipped, 'lines');
  statRow('view drops (view → page)', view.viewDropped, 'lines');
  statRow('ring drops (cycle → telemetry)', view.ringDropped, 'samples');
  if (view.last) statRow('saturated torques', view.last.saturated_total, 'since start');
}

function statRow(label, value, unit) {
  const body = document.querySelector('#stats tbody');
  let row = body.querySelector(`tr[data-key="${label}"]`);
  if (!row) {
    row = document.createElement('tr');
    row.dataset.key = label;
    row.append(document.createElement('td'), document.createElement('td'));
    row.children[0].textContent = label;
    row.children[1].className = 'num';
    body.append(row);
  }
  row.children[1].textContent = `${value} ${unit || ''}`;
}

const fmt = (x) => (typeof x === 'number' ? Number(x.toPrecision(6)).toString() : String(x));
const pct = (p) => (p ? `p50 ${fmt(p.p50_us)}, p99 ${fmt(p.p99_us)}, max ${fmt(p.max_us)}` : 'none');

async function pollStatus() {
  try {
    const r = await fetch('/api/status');
    const s = await r.json();
    const badge = document.getElementById('state');
    if (!s.ok) {
      badge.textContent = 'no daemon';
      badge.className = 'badge';
      document.getElementById('cause').textContent = s.error;
      return;
    }
    // First, so that a status without the statistics below still shows its last stop.
    if (s.last_stop_file && s.last_stop_file !== view.lastStopFile) loadLastStop(s.last_stop_file);
    if (!s.last_stop_file) {
      document.getElementById('last-stop-text').textContent = 'none: the daemon\'s status names no last_stop_file';
    }
    badge.textContent = s.state;
    badge.className = `badge ${s.state}`;
    document.getElementById('cause').textContent = s.state_cause ? `stop cause: ${s.state_cause}` : '';
    statRow('cycles', s.cycles, `at ${fmt(s.rate_hz)} Hz`);
    statRow('wake-up latency', pct(s.wakeup_latency), 'µs');
    statRow('compute time', pct(s.compute_time), 'µs');
    statRow('missed feedback', s.missed_feedback, 'frames');
    statRow('overruns', s.overruns, 'periods');
    statRow('telemetry dropped', s.telemetry_dropped, 'records');
    statRow('tank', fmt(s.tank), 'J');
    statRow('reclaimed', fmt(s.reclaimed), 'J');
    statRow('damper extracted', fmt(s.damper_extracted), 'J');
    statRow('injected master / slave', `${fmt(s.injected_master)} / ${fmt(s.injected_slave)}`, 'J');

  } catch (e) {
    document.getElementById('state').textContent = 'view unreachable';
  }
}

// The flight recorder's file (status field last_stop_file): a "# {json}" header (cause, cycle,
// time), the column names, one row per cycle with the stop's row last. The panel plots the
// positions and the tank against the first column (time); the header's cause is the caption.
const kLastStopColumns = ['master_position_m', 'slave_position_m', 'master_position_rad',
  'slave_position_rad', 'tank_J'];
async function loadLastStop(file) {
  const text = document.getElementById('last-stop-text');
  const r = await fetch('/last-stop.csv');
  if (!r.ok) {
    text.textContent = `${file}: ${(await r.json()).error}`;
    return;
  }
  view.lastStopFile = file;
  let lines = (await r.text()).split('\n').filter((l) => l.length > 0);
  let header = null;
  if (lines.length > 0 && lines[0].startsWith('#')) {
    try { header = JSON.parse(lines[0].slice(1)); } catch (e) { header = null; }
    lines = lines.slice(1);
  }
  const names = (lines[0] || '').split(',');
  const keep = [0, ...names.map((n, i) => (i > 0 && kLastStopColumns.some((k) => n.startsWith(k)) ? i : -1))
    .filter((i) => i > 0)];
  const rows = lines.slice(1).map((l) => { const c = l.split(','); return keep.map((i) => Number(c[i])); });
  const cause = header ? `: ${header.cause} at cycle ${header.cycle}, ${fmt(header.time_s)} s` : '';
  text.textContent = `${file}${cause} (${rows.length} rows)`;
  if (rows.length === 0 || keep.length < 2) return;
  new Dygraph(document.getElementById('last-stop'), rows,
    { labels: keep.map((i) => names[i]), legend: 'always', axisLabelFontSize: 11 });
}

async function loadTunables() {
  const r = await fetch('/api/tunables');
  const t = await r.json();
  const body = document.querySelector('#tunables tbody');
  body.replaceChildren();
  if (!t.ok) {
    document.getElementById('set-mode').textContent = t.error;
    return;
  }
  for (const k of t.tunables) {
    const row = document.createElement('tr');
    const key = document.createElement('td');
    key.textContent = k.key + (k.per_joint ? '[i]' : '');
    key.title = k.what;
    const value = document.createElement('td');
    value.className = 'num';
    value.textContent = k.switch ? k.values.map((v) => (v ? 'true' : 'false')).join(', ')
                                 : k.values.map(fmt).join(', ');
    const range = document.createElement('td');
    const span = document.createElement('span');
    span.className = 'range';
    span.textContent = k.switch ? 'true | false' : `${k.magnitude ? '±' : ''}[${fmt(k.min)}, ${fmt(k.max)}]`;
    range.append(span, ' ');
    const unit = document.createElement('span');
    unit.className = 'unit';
    unit.textContent = k.switch ? '' : k.unit;
    range.append(unit);
    row.append(key, value, range);
    if (view.allowSet) {
      const cell = document.createElement('td');
      const input = document.createElement('input');
      input.className = 'value';
      input.placeholder = 'new value';
      const button = document.createElement('button');
      button.textContent = 'set';
      button.addEventListener('click', () => setValue(k.key, input.value));
      cell.append(input, button);
      row.append(cell);
    }
    body.append(row);
  }
}

// Through the daemon's own set: the same ranges, the same `old → new` line in its log.
async function setValue(key, value) {
  const out = document.getElementById('set-result');
  const r = await fetch('/api/set', {
    method: 'POST', headers: { 'Content-Type': 'application/x-www-form-urlencoded', 'X-Teleop-View': '1' },
    body: new URLSearchParams({ key, value }).toString(),
  });
  const j = await r.json();
  out.className = j.ok ? '' : 'error';
  out.textContent = j.ok ? j.message : j.error;
  loadTunables();
}

function onMessage(e) {
  const m = JSON.parse(e.data);
  if (m.type === 'window') onWindow(m);
  else if (m.type === 'histogram') {
    if (!view.histogram || m.t > view.histogram.t) view.histogram = m;
  }
  else if (m.type === 'daemon') {
    document.getElementById('connection').textContent = m.connected ? 'streaming' : `stream ended: ${m.error}`;
  } else if (m.allow_set !== undefined) {  // the view's own first message
    view.allowSet = m.allow_set;
    document.getElementById('set-mode').textContent = m.allow_set
      ? 'Editing on (--allow-set): each change is the daemon\'s set, with its ranges and its log line.'
      : 'Read-only (teleopctl view without --allow-set).';
    document.getElementById('connection').textContent =
      m.daemon_connected ? 'streaming' : `no stream: ${m.daemon_error}`;
    loadTunables();
  }
}

const stream = new EventSource('/api/stream');
stream.onmessage = onMessage;
stream.addEventListener('view_dropped', (e) => { view.viewDropped = Number(e.data); });
setInterval(redraw, REDRAW_MS);
setInterval(pollStatus, 1000);
pollStatus();
