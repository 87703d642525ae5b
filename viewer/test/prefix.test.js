// Mode 3 (SIB 1.4, spec 5.4) without the Rust binary or the corpus: the code lengths
// against the spec's check value, and small files written here from the spec (a
// writer of its own: canonical codes from the lengths, MSB-first bits, runs and
// escapes), whose frames are computed here too, plus the rejections of 5.4.5 with
// their codes and offsets.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const { decode, SibError, crc32, prefixLengthsCrc, prefixCodeLengths } = require('../sib-decoder.js');

test('the prefix code lengths match the spec check value 0x18D458FA', () => {
  assert.strictEqual(prefixLengthsCrc(), 0x18d458fa);
});

test('every model gives a complete code of lengths 1..15', () => {
  for (let id = 1; id <= 240; id++) {
    const len = prefixCodeLengths(id);
    assert.strictEqual(len.length, 75);
    let kraft = 0; // in units of 2^-15
    for (const l of len) {
      assert.ok(l >= 1 && l <= 15, 'model ' + id + ': length ' + l);
      kraft += 2 ** (15 - l);
    }
    assert.strictEqual(kraft, 2 ** 15, 'model ' + id + ': Kraft sum');
  }
});

// ------------------------------------------------------------------ a small writer
// Spec 5.4.3 step 4, written again here: canonical codes from the lengths.
function canonicalCodes(lengths) {
  const count = new Array(16).fill(0);
  for (const l of lengths) count[l]++;
  const next = [];
  let code = 0;
  for (let len = 1; len <= 15; len++) {
    code = (code + count[len - 1]) << 1; // count[0] = 0: no length is 0
    next[len] = code;
  }
  return Array.from(lengths, (len) => ({ len, code: next[len]++ }));
}

// Items of a column: a residual q, or a run {run: n} (n = 2, 4, 8, 16).
const run = (n) => ({ run: n });
// Spec 5.3.4 / 5.4.1: the symbol of an item, and an escape's E raw bits.
function symbolOf(item) {
  if (typeof item === 'object') return { s: 70 + Math.log2(item.run) };
  const a = Math.abs(item);
  if (a <= 15) return { s: item < 0 ? 2 * a - 1 : 2 * a };
  const E = Math.floor(Math.log2(a));
  return { s: 31 + 2 * (E - 4) + (item < 0 ? 1 : 0), E, R: a - 2 ** E };
}
function rowsOf(items) {
  return items.reduce((t, it) => t + (typeof it === 'object' ? it.run : 1), 0);
}

// MSB-first bit writer; `at` records the bit position where each item starts.
function writeStream(columns) {
  const bytes = [];
  let pos = 0;
  const put = (value, k) => {
    for (let i = k - 1; i >= 0; i--) {
      if ((pos & 7) === 0) bytes.push(0);
      if (Math.floor(value / 2 ** i) & 1) bytes[bytes.length - 1] |= 0x80 >> (pos & 7);
      pos++;
    }
  };
  const at = [];
  for (const col of columns) {
    if (col.model === 0 || col.model > 240) continue; // model > 240: rejected before the stream
    const codes = canonicalCodes(prefixCodeLengths(col.model));
    const starts = [];
    for (const item of col.items) {
      starts.push(pos);
      const { s, E, R } = symbolOf(item);
      put(codes[s].code, codes[s].len);
      if (E) put(R, E);
    }
    at.push(starts);
  }
  return { bytes: Uint8Array.from(bytes), bits: pos, at };
}

function chunk(type, payload) {
  const out = new Uint8Array(12 + payload.length);
  const v = new DataView(out.buffer);
  v.setUint32(0, payload.length, true);
  for (let i = 0; i < 4; i++) out[4 + i] = type.charCodeAt(i);
  out.set(payload, 8);
  v.setUint32(8 + payload.length, crc32(out, 4, 8 + payload.length), true);
  return out;
}
function concat(parts) {
  const out = new Uint8Array(parts.reduce((n, p) => n + p.length, 0));
  let i = 0;
  for (const p of parts) {
    out.set(p, i);
    i += p.length;
  }
  return out;
}

// A whole file. Returns the bytes and, per segment, the absolute offsets a test
// needs: the chunk, its payload, its stream and its crc field, and the stream's
// writer output (bit positions of the items).
function buildFile(spec) {
  const { M, order, F, nd, n, pose } = spec;
  const m = order.length;
  const head = new Uint8Array(24 + Math.ceil(M / 8) + 2 * m + 4 * M);
  const hv = new DataView(head.buffer);
  head[0] = 1;
  head[1] = spec.minor === undefined ? 4 : spec.minor;
  head[3] = 8;
  hv.setUint32(4, 120, true);
  hv.setUint32(8, 1, true);
  hv.setUint32(12, n, true);
  hv.setUint16(16, M, true);
  hv.setUint16(18, m, true);
  hv.setUint16(20, F, true);
  hv.setUint16(22, nd, true);
  for (const k of order) head[24 + (k >> 3)] |= 1 << (k & 7);
  order.forEach((k, j) => hv.setUint16(24 + Math.ceil(M / 8) + 2 * j, k, true));
  pose.forEach((x, k) => hv.setFloat32(24 + Math.ceil(M / 8) + 2 * m + 4 * k, x, true));
  const parts = [Uint8Array.from([0x8a, 0x53, 0x49, 0x42, 0x0d, 0x0a, 0x1a, 0x0a]), chunk('HEAD', head)];
  let at = 8 + 12 + head.length;
  const segs = [];
  let first = 1;
  for (const seg of spec.segments) {
    const r = seg.floats.length;
    const c = m - F;
    const written = writeStream(seg.columns);
    const stream = seg.stream ? seg.stream(written.bytes) : written.bytes;
    const a = seg.anchor ? 4 * m : 0;
    const p = new Uint8Array(12 + a + 3 * c + 4 * r * F + stream.length);
    const v = new DataView(p.buffer);
    v.setUint32(0, first, true);
    v.setUint16(4, r, true);
    p[6] = seg.mode === undefined ? 3 : seg.mode;
    p[7] = seg.anchor ? 1 : 0;
    v.setUint32(8, seg.tableLen || 0, true);
    if (seg.anchor) seg.anchor.forEach((x, j) => v.setFloat32(12 + 4 * j, x, true));
    seg.columns.forEach((col, i) => {
      p[12 + a + 3 * i] = col.step;
      p[12 + a + 3 * i + 1] = col.predictor;
      p[12 + a + 3 * i + 2] = col.model;
    });
    const floatsAt = 12 + a + 3 * c;
    seg.floats.forEach((row, t) => row.forEach((x, j) => v.setFloat32(floatsAt + 4 * (t * F + j), x, true)));
    p.set(stream, floatsAt + 4 * r * F);
    segs.push({ chunk: at, payload: at + 8, stream: at + 8 + floatsAt + 4 * r * F, crc: at + 8 + p.length, written, streamLen: stream.length });
    parts.push(chunk('SEGM', p));
    at += 12 + p.length;
    first += r;
  }
  parts.push(chunk('DONE', new Uint8Array(0)));
  return { bytes: concat(parts), segs };
}

// The frames, straight from spec 5.3.1, 5.3.2 and 7.1 in binary64: every value
// the files below produce is a small multiple of a power of two, exact in binary32
// and in every intermediate, so no rounding happens (checked value by value).
// Step codes here are multiples of 8, so MANT[k & 7] = 1 and the step is a power of two.
const stepOf = (code) => 2 ** ((code >> 3) - 16);
function expectedFrames(spec) {
  const { M, order, F, pose } = spec;
  const m = order.length;
  const P = pose.slice();
  const frames = [P.slice()];
  for (const seg of spec.segments) {
    if (seg.anchor) order.forEach((k, j) => (P[k] = seg.anchor[j]));
    const q = seg.columns.map((col) => {
      const out = [];
      for (const item of col.model === 0 ? [] : col.items) {
        if (typeof item === 'object') for (let i = 0; i < item.run; i++) out.push(0);
        else out.push(item);
      }
      return out;
    });
    const P2 = seg.columns.map((_, i) => P[order[F + i]]);
    seg.floats.forEach((row, t) => {
      for (let j = 0; j < F; j++) P[order[j]] += row[j];
      seg.columns.forEach((col, i) => {
        assert.strictEqual(col.step % 8, 0, 'the test only uses steps that are powers of two');
        const k = order[F + i];
        const P1 = P[k];
        const pred = col.predictor === 0 ? P1 : col.predictor === 1 ? P1 + (P1 - P2[i]) * 0.5 : P1 + (P1 - P2[i]);
        P2[i] = P1;
        P[k] = pred + (col.model === 0 ? 0 : q[i][t]) * stepOf(col.step);
      });
      frames.push(P.slice());
    });
  }
  const flat = frames.flat();
  assert.strictEqual(flat.length, spec.n * M);
  for (const x of flat) assert.strictEqual(Math.fround(x), x, x + ' is not exact in binary32');
  return flat;
}

// Four source DOFs, coded in the order 3, 0, 2, 1; DOF 3 is the float column (F = 1),
// then three predicted columns: step 1.0 / previous / model 1 (a run, an escape of
// E = 5 and one of E = 23), model 0 (nothing in the stream), and step 0.5 / slope /
// model 240 (a run that ends exactly at the last row). Segment 1 is anchored and
// uses half slope with escapes of E = 4, both signs.
const BIG = -(2 ** 23 + 12345);
function baseSpec() {
  const floats = (r) => Array.from({ length: r }, (_, t) => [t % 3 === 0 ? 0.5 : -0.25]);
  return {
    M: 4, order: [3, 0, 2, 1], F: 1, nd: 12, n: 21, pose: [10, -3.5, 0, 100],
    segments: [
      {
        floats: floats(12),
        columns: [
          { step: 128, predictor: 0, model: 1, items: [run(4), 0, 3, -1, 37, run(2), BIG, 0] },
          { step: 40, predictor: 2, model: 0 },
          { step: 120, predictor: 2, model: 240, items: [2, -1, run(8), run(2)] },
        ],
      },
      {
        anchor: [1, 20, 7.25, 0],
        floats: floats(8),
        columns: [
          { step: 136, predictor: 1, model: 17, items: [16, -16, run(4), run(2)] },
          { step: 0, predictor: 1, model: 0 },
          { step: 120, predictor: 2, model: 240, items: [run(4), run(2), 1, 0] },
        ],
      },
    ],
  };
}

// To try the files of this test on another decoder (e.g. the Rust reference's
// `sibap conformance decode`): PREFIX_TEST_DUMP=DIR writes each one there.
let dumped = 0;
function dump(bytes) {
  if (process.env.PREFIX_TEST_DUMP) require('fs').writeFileSync(require('path').join(process.env.PREFIX_TEST_DUMP, 'pfx-test-' + dumped++ + '.sib'), bytes);
  return bytes;
}

function reject(bytes) {
  try {
    decode(dump(bytes));
  } catch (e) {
    assert.ok(e instanceof SibError, String(e && e.stack));
    return e;
  }
  assert.fail('accepted');
}

test('a hand-written mode-3 file decodes to the frames of spec 5.3.2', () => {
  const spec = baseSpec();
  const { bytes, segs } = buildFile(spec);
  for (const seg of spec.segments) for (const col of seg.columns) if (col.items) assert.strictEqual(rowsOf(col.items), seg.floats.length);
  // Segment 0's stream ends inside a byte (4 padding bits), segment 1's on a byte
  // boundary (no padding): the two cases of [R-PFX-4] below.
  assert.deepStrictEqual(segs.map((s) => s.written.bits % 8), [4, 0]);
  const got = decode(dump(bytes));
  assert.deepStrictEqual(Array.from(got.frames), expectedFrames(spec));
  // A few values worked out by hand: DOF 0 after the E = 23 escape, DOF 1 in the
  // anchored segment (half slope, step 2).
  assert.strictEqual(got.frames[4 * 11 + 0], 10 + 3 - 1 + 37 + BIG);
  assert.deepStrictEqual(Array.from({ length: 8 }, (_, t) => got.frames[4 * (13 + t) + 0]), [52, 36, 28, 24, 22, 21, 20.5, 20.25]);
});

test('mode 3 decodes whatever version_minor says', () => {
  for (const minor of [0, 1, 3, 4, 255]) {
    const spec = Object.assign(baseSpec(), { minor });
    assert.deepStrictEqual(Array.from(decode(dump(buildFile(spec).bytes)).frames), expectedFrames(spec));
  }
});

test('a long segment of runs of 16', () => {
  // 40 000 rows of one predicted column, model 1: runs of 16 and a residual at the
  // end; the second pass keeps one position per column, not 40 000 residuals.
  const r = 40000;
  const items = [];
  for (let i = 0; i < (r - 1) / 16 - 1; i++) items.push(run(16));
  while (rowsOf(items) < r - 1) items.push(0);
  items.push(-5);
  const spec = {
    M: 1, order: [0], F: 0, nd: r, n: r + 1, pose: [1],
    segments: [{ floats: Array.from({ length: r }, () => []), columns: [{ step: 128, predictor: 0, model: 1, items }] }],
  };
  const got = decode(dump(buildFile(spec).bytes)).frames;
  assert.strictEqual(got[r - 1], 1);
  assert.strictEqual(got[r], -4);
});

test('[R-PFX-2] a run past the last row: BAD_STREAM at the byte of its code', () => {
  const spec = baseSpec();
  spec.segments[1].columns[2].items = [run(4), run(2), 1, run(2)]; // 9 rows of 8
  const { bytes, segs } = buildFile(spec);
  const s = segs[1];
  const e = reject(bytes);
  const runBit = s.written.at[1][3];
  assert.strictEqual(e.code + ' @' + e.offset, 'BAD_STREAM @' + (s.stream + Math.floor(runBit / 8)));
  // A run of 16 where 2 rows are left, in the first column of segment 0.
  const spec2 = baseSpec();
  spec2.segments[0].columns[0].items = [run(4), 0, 3, -1, 37, run(2), BIG, run(16)];
  const b2 = buildFile(spec2);
  const e2 = reject(b2.bytes);
  assert.strictEqual(e2.code + ' @' + e2.offset, 'BAD_STREAM @' + (b2.segs[0].stream + Math.floor(b2.segs[0].written.at[0][7] / 8)));
});

test('[R-PFX-3] a stream that runs out: BAD_STREAM at the crc field', () => {
  // Cut inside a code: drop the last byte of segment 1's stream.
  const spec = baseSpec();
  spec.segments[1].stream = (s) => s.subarray(0, s.length - 1);
  const { bytes, segs } = buildFile(spec);
  const e = reject(bytes);
  assert.strictEqual(e.code + ' @' + e.offset, 'BAD_STREAM @' + segs[1].crc);
  // Cut inside an escape's raw bits: segment 0 ending with the E = 23 escape (the
  // last column has model 0 here), one byte short.
  const spec2 = baseSpec();
  spec2.segments[0].columns[0].items = [run(4), 0, 3, -1, 37, run(2), 0, BIG];
  spec2.segments[0].columns[2].model = 0;
  spec2.segments[0].stream = (s) => s.subarray(0, s.length - 1);
  const b2 = buildFile(spec2);
  const e2 = reject(b2.bytes);
  assert.strictEqual(e2.code + ' @' + e2.offset, 'BAD_STREAM @' + b2.segs[0].crc);
  assert.match(e2.detail, /raw bits/);
  // Every shorter stream of segment 0, down to one byte, fails the same way.
  const full = buildFile(baseSpec()).segs[0].streamLen;
  for (let keep = 1; keep < full; keep++) {
    const spec3 = baseSpec();
    spec3.segments[0].stream = (s) => s.subarray(0, keep);
    const b3 = buildFile(spec3);
    const e3 = reject(b3.bytes);
    assert.strictEqual(e3.code + ' @' + e3.offset, 'BAD_STREAM @' + b3.segs[0].crc, 'stream cut to ' + keep + ' bytes');
  }
});

test('[R-PFX-4] padding bits, then bytes after the stream', () => {
  for (const bit of [1, 0x80 >> (buildFile(baseSpec()).segs[0].written.bits % 8)]) {
    const spec = baseSpec();
    spec.segments[0].stream = (s) => Uint8Array.from(s, (x, i) => (i === s.length - 1 ? x | bit : x));
    const { bytes, segs } = buildFile(spec);
    const e = reject(bytes);
    assert.strictEqual(e.code + ' @' + e.offset, 'BAD_STREAM @' + (segs[0].stream + segs[0].streamLen - 1), 'padding bit 0x' + bit.toString(16));
  }
  for (const extra of [[0], [0xff], [0, 0, 0]]) {
    const spec = baseSpec();
    spec.segments[1].stream = (s) => concat([s, Uint8Array.from(extra)]);
    const { bytes, segs } = buildFile(spec);
    const e = reject(bytes);
    assert.strictEqual(e.code + ' @' + e.offset, 'BAD_STREAM @' + (segs[1].stream + segs[1].streamLen - extra.length));
  }
  // Set padding and a byte after it: the padding is reported.
  const spec = baseSpec();
  spec.segments[0].stream = (s) => concat([Uint8Array.from(s, (x, i) => (i === s.length - 1 ? x | 1 : x)), Uint8Array.of(0)]);
  const { bytes, segs } = buildFile(spec);
  assert.strictEqual(reject(bytes).offset, segs[0].stream + segs[0].streamLen - 2);
});

test('[R-PFX-1] the stream length: BAD_LENGTH at the payload offset', () => {
  const spec = baseSpec();
  spec.segments[0].stream = () => new Uint8Array(0);
  const { bytes, segs } = buildFile(spec);
  const e = reject(bytes);
  assert.strictEqual(e.code + ' @' + e.offset, 'BAD_LENGTH @' + segs[0].payload);
  // No column with a model: the stream must be empty.
  const spec2 = baseSpec();
  for (const col of spec2.segments[1].columns) col.model = 0;
  const ok = decode(dump(buildFile(spec2).bytes)); // empty stream: accepted
  assert.strictEqual(ok.frames.length, 21 * 4);
  spec2.segments[1].stream = () => Uint8Array.of(0);
  const b2 = buildFile(spec2);
  const e2 = reject(b2.bytes);
  assert.strictEqual(e2.code + ' @' + e2.offset, 'BAD_LENGTH @' + b2.segs[1].payload);
});

test('mode 3 check order: fields, then stream order, then padding, then OVERFLOW', () => {
  // A run past the end in the first column and a stream cut short: the run, which
  // comes first in the stream, is reported.
  let spec = baseSpec();
  spec.segments[0].columns[0].items = [run(4), 0, 3, -1, 37, run(2), BIG, run(4)];
  spec.segments[0].stream = (s) => s.subarray(0, s.length - 1);
  let f = buildFile(spec);
  assert.strictEqual(reject(f.bytes).offset, f.segs[0].stream + Math.floor(f.segs[0].written.at[0][7] / 8));
  // A model above 240 comes before the stream (here also cut short).
  spec = baseSpec();
  spec.segments[0].columns[2].model = 241;
  spec.segments[0].stream = (s) => s.subarray(0, 1);
  f = buildFile(spec);
  let e = reject(f.bytes);
  assert.strictEqual(e.code + ' @' + e.offset, 'BAD_FIELD @' + (f.segs[0].payload + 12 + 3 * 2 + 2));
  // Modes above 3 are unknown; a mode-3 segment has no table.
  spec = baseSpec();
  spec.segments[0].mode = 4;
  f = buildFile(spec);
  e = reject(f.bytes);
  assert.strictEqual(e.code + ' @' + e.offset, 'UNKNOWN_CODING_MODE @' + (f.segs[0].payload + 6));
  spec = baseSpec();
  spec.segments[0].tableLen = 1;
  f = buildFile(spec);
  e = reject(f.bytes);
  assert.strictEqual(e.code + ' @' + e.offset, 'BAD_TABLE_LEN @' + (f.segs[0].payload + 8));
  // A float column that overflows: OVERFLOW at the chunk, after a valid stream...
  spec = baseSpec();
  spec.segments[1].floats = spec.segments[1].floats.map(() => [3e38]);
  f = buildFile(spec);
  e = reject(f.bytes);
  assert.strictEqual(e.code + ' @' + e.offset, 'OVERFLOW @' + f.segs[1].chunk);
  // ...and BAD_STREAM first when the stream is faulty too.
  spec.segments[1].stream = (s) => concat([s, Uint8Array.of(0)]);
  f = buildFile(spec);
  e = reject(f.bytes);
  assert.strictEqual(e.code + ' @' + e.offset, 'BAD_STREAM @' + (f.segs[1].stream + f.segs[1].streamLen - 1));
});

test('damaged mode-3 segments fail only with SibError, never hang', () => {
  const { bytes, segs } = buildFile(baseSpec());
  let seed = 0x9e3779b9;
  const below = (n) => {
    seed ^= seed << 13;
    seed ^= seed >>> 17;
    seed ^= seed << 5;
    return (seed >>> 0) % n;
  };
  const seen = {};
  for (let i = 0; i < 2000; i++) {
    const b = Uint8Array.from(bytes);
    const s = segs[below(2)];
    // Mostly the stream, sometimes the columns and floats before it.
    for (let k = 0, n = 1 + below(3); k < n; k++) {
      const at = below(4) === 0 ? s.payload + 12 + below(s.stream - s.payload - 12) : s.stream + below(s.streamLen);
      b[at] = below(2) ? b[at] ^ (1 << below(8)) : below(256);
    }
    const len = s.crc - s.payload;
    new DataView(b.buffer).setUint32(s.crc, crc32(b, s.chunk + 4, s.payload + len), true);
    try {
      decode(b);
      seen.decoded = (seen.decoded || 0) + 1;
    } catch (e) {
      assert.ok(e instanceof SibError, String(e && e.stack));
      assert.ok(e.offset >= s.chunk && e.offset <= s.crc, e.message);
      seen[e.code] = (seen[e.code] || 0) + 1;
    }
  }
  assert.ok(seen.BAD_STREAM > 100 && seen.decoded > 10, JSON.stringify(seen));
});
