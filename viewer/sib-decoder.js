// SIB 1.5 decoder (SIB 1.4 files and compact files) in plain JavaScript, written from spec/SIB.md (with the Rust
// reference, src/container/*.rs, as the tie-breaker). One file, no dependencies, so
// that `sibap view` can inline it into a self-contained page and Node can run it
// over the conformance suite (viewer/sib-decode-cli.js).
//
// UMD: `require('./sib-decoder.js')` under Node, `globalThis.SibDecoder` in a page.
//
// Why the arithmetic looks the way it does:
// - Every reconstructed value is a binary32 value. JavaScript computes in binary64;
//   rounding a binary64 sum, difference or product of two binary32 values back to
//   binary32 (Math.fround, or a store into a Float32Array) gives exactly the
//   correctly rounded binary32 result, because 53 >= 2*24 + 2 (double rounding is
//   innocuous for + - *). So each spec operation is one JS operation followed by one
//   fround, in the spec's order, which is what [R-DEC-1] and [R-PRED-5] demand.
// - rANS states are unsigned 32-bit: they are kept as non-negative Numbers (exact
//   below 2^53) and only combined with `>>>`, `&` on values that fit, never `<<` on
//   a state (that would go through int32 and flip the sign).
// - Errors are SibError objects carrying the spec's code name, number and absolute
//   byte offset; nothing else is thrown for any input (every read is bounds-checked
//   against lengths that were validated first, in the spec's order of checks).
(function (root, factory) {
  'use strict';
  if (typeof module === 'object' && module.exports) module.exports = factory();
  else root.SibDecoder = factory();
})(typeof globalThis !== 'undefined' ? globalThis : this, function () {
  'use strict';

  // Spec section 9: the stable codes.
  const CODES = {
    BAD_SIGNATURE: 1, TRUNCATED: 2, BAD_CHUNK_TYPE: 3, BAD_CRC: 4, MISSING_HEADER: 5,
    DUPLICATE_HEADER: 6, CHUNK_ORDER: 7, UNKNOWN_CRITICAL_CHUNK: 8, TRAILING_DATA: 9,
    FRAME_COUNT: 10, UNSUPPORTED_VERSION: 11, BAD_FIELD: 12, BAD_LENGTH: 13,
    BAD_DOF_MASK: 14, NON_FINITE: 15, SEGMENT_ORDER: 16, BAD_ROW_COUNT: 17,
    UNKNOWN_CODING_MODE: 18, BAD_TABLE_LEN: 19, INDEX_OUT_OF_RANGE: 20, OVERFLOW: 21,
    BAD_SKELETON: 22, LIMIT_EXCEEDED: 23, BAD_STREAM: 24,
  };

  class SibError extends Error {
    constructor(code, offset, detail) {
      // The message starts with the reference decoder's format, `CODE at byte N: ...`,
      // which is what the conformance runner parses (conformance.rs find_error_code).
      super(code + ' at byte ' + offset + ': ' + detail);
      this.name = 'SibError';
      this.code = code;
      this.number = CODES[code];
      this.offset = offset;
      this.detail = detail;
    }
  }
  function fail(code, offset, detail) {
    throw new SibError(code, offset, detail);
  }

  // Spec section 8 defaults (src/container/limits.rs).
  const DEFAULT_LIMITS = Object.freeze({
    max_source_dofs: 1024,
    max_frames: 1 << 24,
    max_decoded_bytes: 2 ** 30,
    max_chunk_bytes: 16 * 2 ** 20,
    max_joints: 1024,
  });

  const SIGNATURE = [0x8a, 0x53, 0x49, 0x42, 0x0d, 0x0a, 0x1a, 0x0a];
  const HEAD_FIXED = 24;
  const SEGM_FIXED = 12;

  // ---------------------------------------------------------------- CRC-32 (R-CHUNK-3)
  const CRC_TABLE = (function () {
    const t = new Uint32Array(256);
    for (let n = 0; n < 256; n++) {
      let c = n;
      for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
      t[n] = c >>> 0;
    }
    return t;
  })();
  function crc32(bytes, start, end, crc) {
    let c = (crc === undefined ? 0xffffffff : crc ^ 0xffffffff) >>> 0;
    for (let i = start; i < end; i++) c = CRC_TABLE[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
    return (c ^ 0xffffffff) >>> 0;
  }

  // ---------------------------------------------------------------- byte helpers
  // Callers have checked that the bytes are present.
  function u16(b, i) {
    return b[i] | (b[i + 1] << 8);
  }
  function u32(b, i) {
    return (b[i] | (b[i + 1] << 8) | (b[i + 2] << 16)) + b[i + 3] * 0x1000000;
  }
  // One DataView over the whole input reads every f32 (little-endian).
  function isLetter(c) {
    return (c >= 0x41 && c <= 0x5a) || (c >= 0x61 && c <= 0x7a);
  }
  function popcount8(x) {
    x = x - ((x >>> 1) & 0x55);
    x = (x & 0x33) + ((x >>> 2) & 0x33);
    return (x + (x >>> 4)) & 0x0f;
  }
  function typeName(b, i) {
    return String.fromCharCode(b[i], b[i + 1], b[i + 2], b[i + 3]);
  }

  // ---------------------------------------------------------------- mode 2 tables
  // Spec 5.3.1: step(k) = MANT[k & 7] * 2^((k >> 3) - 16), exact in binary32.
  const MANT_BITS = [0x3f800000, 0x3f8b95c2, 0x3f9837f0, 0x3fa5fed7, 0x3fb504f3, 0x3fc5672a, 0x3fd744fd, 0x3feac0c7];
  const STEPS = (function () {
    const f = new Float32Array(1);
    const u = new Uint32Array(f.buffer);
    const out = new Float32Array(256);
    for (let k = 0; k < 256; k++) {
      u[0] = MANT_BITS[k & 7];
      const mant = f[0];
      out[k] = Math.fround(mant * 2 ** ((k >> 3) - 16));
    }
    return out;
  })();

  // Spec 5.3.3: the 240 static models, integer arithmetic only. Every intermediate
  // stays below 2^53 (w[0] <= 2^37 and the products below 2^53), so Numbers are exact.
  const DECAY = [16, 40, 64, 88, 112, 136, 160, 184, 204, 220, 232, 241, 247, 252, 255];
  const SYMBOLS = 71;
  let MODELS = null; // MODELS[id - 1] = Uint16Array(72) cumulative frequencies
  function models() {
    if (MODELS) return MODELS;
    const out = [];
    for (let t = 0; t < 15; t++) {
      const dir = new Array(16).fill(0);
      const cls = new Array(24).fill(0);
      let g = 2 ** 24;
      let k = 1;
      while (g > 0 && k < 2 ** 24) {
        if (k <= 15) dir[k] = g;
        else cls[31 - Math.clz32(k)] += g;
        g = Math.floor((g * DECAY[t]) / 256);
        k += 1;
      }
      for (let z = 0; z < 16; z++) {
        const w = new Array(SYMBOLS);
        w[0] = 2 ** (24 + z - 2);
        for (let s = 1; s <= 30; s++) w[s] = dir[(s + 1) >> 1];
        for (let s = 31; s <= 70; s++) w[s] = cls[4 + ((s - 31) >> 1)];
        let W = 0;
        for (let s = 0; s < SYMBOLS; s++) W += w[s];
        const f = new Array(SYMBOLS);
        let sum = 0;
        for (let s = 0; s < SYMBOLS; s++) {
          f[s] = 1 + Math.floor((w[s] * (32768 - 71)) / W);
          sum += f[s];
        }
        f[0] += 32768 - sum;
        const cum = new Uint16Array(SYMBOLS + 1);
        for (let s = 0; s < SYMBOLS; s++) cum[s + 1] = cum[s] + f[s];
        out.push(cum);
      }
    }
    MODELS = out;
    return out;
  }
  // Slot -> symbol for one model (32768 entries), built the first time a file uses
  // the model: the decode loop is then one look-up per symbol.
  const SLOT_TABLES = new Map();
  function slotTable(id) {
    let t = SLOT_TABLES.get(id);
    if (!t) {
      const cum = models()[id - 1];
      t = new Uint8Array(32768);
      for (let s = 0; s < SYMBOLS; s++) t.fill(s, cum[s], cum[s + 1]);
      SLOT_TABLES.set(id, t);
    }
    return t;
  }
  // The check value spec 5.3.3 publishes (0xB9ABE1DE): CRC-32 of all cum tables as
  // 72 x u16 little-endian, model 1 first.
  function modelsCrc() {
    const bytes = new Uint8Array(240 * 72 * 2);
    let i = 0;
    for (const cum of models()) {
      for (let s = 0; s <= SYMBOLS; s++) {
        bytes[i++] = cum[s] & 0xff;
        bytes[i++] = cum[s] >> 8;
      }
    }
    return crc32(bytes, 0, bytes.length);
  }

  // ---------------------------------------------------------------- mode 3 codes
  // Spec 5.4.1: the 71 residual symbols of 5.3.4 plus the run symbols 71..74
  // (2, 4, 8, 16 zeros). Codes are at most 15 bits long.
  const PFX_SYMBOLS = 75;
  const PFX_MAX_LEN = 15;

  // Spec 5.4.2: the symbol weights of model `id`, exact. The products go up to
  // 2^80 (D * P[r] * 2^25, Q * ONE), far past a Number's 2^53, so this is BigInt
  // throughout; it runs once per model, so its speed does not matter.
  function prefixWeights(id) {
    const cum = models()[id - 1];
    const f = (s) => BigInt(cum[s + 1] - cum[s]);
    const ONE = 1n << 40n;
    const f0 = f(0);
    const D = 32768n - f0;
    const w = new Array(PFX_SYMBOLS).fill(0n);
    for (let s = 1; s <= 70; s++) w[s] = (f(s) * ONE) / D;
    const P = [ONE];
    for (let k = 0; k <= 15; k++) P.push((P[k] * f0) >> 15n);
    const Q = P[16];
    w[74] = (Q * ONE) / (ONE - Q);
    for (let r = 0; r <= 15; r++) {
      const v = (D * P[r] * (1n << 25n)) / (ONE - Q);
      if (r & 8) w[73] += v;
      if (r & 4) w[72] += v;
      if (r & 2) w[71] += v;
      if (r & 1) w[0] += v;
    }
    for (let s = 0; s < PFX_SYMBOLS; s++) if (w[s] < 1n) w[s] = 1n;
    return w;
  }

  // Spec 5.4.3 steps 1-3: code lengths from the weights.
  function prefixLengths(w) {
    // Step 1, Huffman. Nodes are numbered leaves 0..74 (= symbol), then new nodes
    // 75, 76, ... as they are made; that numbering is exactly the spec's order
    // among equal weights, so "least" is least (weight, number). A linear scan
    // over the live nodes is plenty for 75 leaves.
    const weight = w.slice();
    const parent = [];
    const live = [];
    for (let s = 0; s < PFX_SYMBOLS; s++) live.push(s);
    const takeLeast = function () {
      let best = 0;
      for (let i = 1; i < live.length; i++) {
        const a = live[i], b = live[best];
        if (weight[a] < weight[b] || (weight[a] === weight[b] && a < b)) best = i;
      }
      return live.splice(best, 1)[0];
    };
    while (live.length > 1) {
      const first = takeLeast();
      const second = takeLeast();
      const node = weight.length;
      weight.push(weight[first] + weight[second]);
      parent[first] = node;
      parent[second] = node;
      live.push(node);
    }
    const bits = [];
    let maxDepth = 0;
    for (let s = 0; s < PFX_SYMBOLS; s++) {
      let d = 0;
      for (let x = s; parent[x] !== undefined; x = parent[x]) d++;
      bits[d] = (bits[d] || 0) + 1;
      if (d > maxDepth) maxDepth = d;
    }
    for (let d = 0; d <= maxDepth; d++) bits[d] = bits[d] || 0;
    // Step 2, the T.81 K.3 adjustment down to 15 bits.
    for (let d = maxDepth; d > PFX_MAX_LEN; d--) {
      while (bits[d] > 0) {
        let j = d - 2;
        while (bits[j] === 0) j--;
        bits[d] -= 2;
        bits[d - 1] += 1;
        bits[j + 1] += 2;
        bits[j] -= 1;
      }
    }
    // Step 3: lengths go to the symbols by decreasing weight (ties: lower symbol
    // first), not back to the leaves they came from.
    const order = [];
    for (let s = 0; s < PFX_SYMBOLS; s++) order.push(s);
    order.sort((a, b) => (w[a] > w[b] ? -1 : w[a] < w[b] ? 1 : a - b));
    const len = new Uint8Array(PFX_SYMBOLS);
    let i = 0;
    for (let l = 1; l <= PFX_MAX_LEN; l++) for (let k = 0; k < bits[l]; k++) len[order[i++]] = l;
    if (i !== PFX_SYMBOLS) throw new Error('internal: code lengths do not cover the 75 symbols');
    return len;
  }

  // Spec 5.4.3 step 4, as a decoding table: the next 15 stream bits (MSB first)
  // index `sym`, which gives the one symbol whose code they start with; `len` gives
  // its length. Built the first time a file uses the model, then kept (one 32 KiB
  // table per model, like mode 2's slot tables).
  const PREFIX_CODES = new Map();
  function prefixCode(id) {
    let code = PREFIX_CODES.get(id);
    if (code) return code;
    const len = prefixLengths(prefixWeights(id));
    const count = new Array(PFX_MAX_LEN + 1).fill(0);
    for (let s = 0; s < PFX_SYMBOLS; s++) count[len[s]]++;
    const next = new Array(PFX_MAX_LEN + 1).fill(0);
    let c = 0;
    for (let l = 1; l <= PFX_MAX_LEN; l++) {
      c = (c + count[l - 1]) << 1;
      next[l] = c;
    }
    const sym = new Uint8Array(1 << PFX_MAX_LEN);
    let filled = 0;
    for (let s = 0; s < PFX_SYMBOLS; s++) {
      const l = len[s];
      const shift = PFX_MAX_LEN - l;
      const from = next[l]++ << shift;
      sym.fill(s, from, from + (1 << shift));
      filled += 1 << shift;
    }
    // The spec promises a complete code (Kraft sum 1); a hole would silently decode
    // as symbol 0, so make sure.
    if (filled !== 1 << PFX_MAX_LEN) throw new Error('internal: prefix code of model ' + id + ' is not complete');
    code = { len, sym };
    PREFIX_CODES.set(id, code);
    return code;
  }

  // The check value spec 5.4.3 publishes (0x18D458FA): CRC-32 of the 240 models'
  // code lengths, 75 bytes each (symbols 0..74), model 1 first.
  function prefixLengthsCrc() {
    const bytes = new Uint8Array(240 * PFX_SYMBOLS);
    for (let id = 1; id <= 240; id++) bytes.set(prefixCode(id).len, (id - 1) * PFX_SYMBOLS);
    return crc32(bytes, 0, bytes.length);
  }

  // ---------------------------------------------------------------- HEAD (section 4)
  function parseHead(b, dv, base, len, limits) {
    if (len < HEAD_FIXED) fail('BAD_LENGTH', base, 'HEAD payload is ' + len + ' bytes, at least 24 needed');
    const major = b[base], minor = b[base + 1], profileByte = b[base + 2], bits = b[base + 3];
    // Bit 7 of the profile byte is POSE_MASKED (SIB 1.2, R-HEAD-15), bit 6
    // COLUMNS_SORTED (SIB 1.3, R-HEAD-16); bits 0-5 the profile.
    const poseMasked = (profileByte & 0x80) !== 0, columnsSorted = (profileByte & 0x40) !== 0, profile = profileByte & 0x3f;
    const num = u32(b, base + 4), den = u32(b, base + 8), n = u32(b, base + 12);
    const M = u16(b, base + 16), m = u16(b, base + 18), F = u16(b, base + 20), nd = u16(b, base + 22);
    if (major !== 1) fail('UNSUPPORTED_VERSION', base, 'version ' + major + '.' + minor + ' is not supported (this decoder reads 1.x)');
    if (profile > 1) fail('BAD_FIELD', base + 2, 'profile ' + profile + ' is not 0 or 1');
    if (bits < 1 || bits > 16) fail('BAD_FIELD', base + 3, 'index_bits ' + bits + ' is not in 1..=16');
    if (num === 0) fail('BAD_FIELD', base + 4, 'rate_num must be at least 1');
    if (den === 0) fail('BAD_FIELD', base + 8, 'rate_den must be at least 1');
    if (n === 0) fail('BAD_FIELD', base + 12, 'frame_count must be at least 1');
    if (n > limits.max_frames) fail('LIMIT_EXCEEDED', base + 12, 'frame_count ' + n + ' exceeds the limit ' + limits.max_frames);
    if (M === 0 || (profile === 1 && M > 296)) fail('BAD_FIELD', base + 16, 'source_dofs ' + M + ' is out of range for the profile');
    if (M > limits.max_source_dofs) fail('LIMIT_EXCEEDED', base + 16, 'source_dofs ' + M + ' exceeds the limit ' + limits.max_source_dofs);
    if (4 * n * M > limits.max_decoded_bytes) fail('LIMIT_EXCEEDED', base + 12, 'decoded size 4*' + n + '*' + M + ' exceeds the limit of ' + limits.max_decoded_bytes + ' bytes');
    if (m > M) fail('BAD_FIELD', base + 18, 'coded_dofs ' + m + ' exceeds source_dofs ' + M);
    if (F > m) fail('BAD_FIELD', base + 20, 'fdf ' + F + ' exceeds coded_dofs ' + m);
    if (nd === 0) fail('BAD_FIELD', base + 22, 'segment_frames must be at least 1');
    const maskLen = (M + 7) >> 3;
    // O: the bytes of column_order, none with sorted columns.
    const orderLen = columnsSorted ? 0 : 2 * m;
    // Masked: the pose mask must be present (step 12a) before its first M bits give
    // p, the number of stored values (12b).
    const poseMaskAt = base + HEAD_FIXED + maskLen + orderLen;
    let want = HEAD_FIXED + maskLen + orderLen + 4 * M;
    if (poseMasked) {
      const least = HEAD_FIXED + 2 * maskLen + orderLen;
      if (len < least) fail('BAD_LENGTH', base, 'HEAD payload is ' + len + ' bytes, its fields and pose_mask need at least ' + least);
      let p = 0;
      for (let k = 0; k < M; k++) p += (b[poseMaskAt + (k >> 3)] >> (k & 7)) & 1;
      want = least + 4 * p;
    }
    if (len !== want) fail('BAD_LENGTH', base, 'HEAD payload is ' + len + ' bytes, its fields say ' + want);
    const maskAt = base + HEAD_FIXED;
    // Padding before popcount, although coded_dofs comes first in the payload (spec 4).
    if (M % 8 !== 0 && b[maskAt + maskLen - 1] >> (M % 8) !== 0) fail('BAD_DOF_MASK', maskAt, 'dof_mask padding bits are not zero');
    let set = 0;
    for (let i = 0; i < maskLen; i++) set += popcount8(b[maskAt + i]);
    if (set !== m) fail('BAD_DOF_MASK', base + 18, 'coded_dofs is ' + m + ' but dof_mask has ' + set + ' bits set');
    const orderAt = maskAt + maskLen;
    const seen = new Uint8Array(M);
    const columnOrder = new Uint16Array(m);
    if (columnsSorted) {
      // The dof_mask's set bits in increasing order (steps 13-14 made them valid).
      for (let k = 0, j = 0; k < M; k++) if ((b[maskAt + (k >> 3)] >> (k & 7)) & 1) columnOrder[j++] = k;
    }
    for (let j = 0; j < m && !columnsSorted; j++) {
      const at = orderAt + 2 * j;
      const k = u16(b, at);
      if (k >= M || ((b[maskAt + (k >> 3)] >> (k & 7)) & 1) === 0 || seen[k]) {
        fail('BAD_DOF_MASK', at, 'column_order[' + j + '] = ' + k + ' is not a distinct coded DOF');
      }
      seen[k] = 1;
      columnOrder[j] = k;
    }
    const poseAt = orderAt + orderLen;
    const initialPose = new Float32Array(M); // +0.0 where a masked pose stores nothing
    if (poseMasked) {
      if (M % 8 !== 0 && b[poseMaskAt + maskLen - 1] >> (M % 8) !== 0) fail('BAD_DOF_MASK', poseMaskAt, 'pose_mask padding bits are not zero');
      let at = poseMaskAt + maskLen;
      for (let k = 0; k < M; k++) {
        if (((b[poseMaskAt + (k >> 3)] >> (k & 7)) & 1) === 0) continue;
        const v = dv.getFloat32(at, true);
        if (!Number.isFinite(v)) fail('NON_FINITE', at, 'initial value of source DOF ' + k + ' is not finite');
        initialPose[k] = v;
        at += 4;
      }
    } else {
      for (let k = 0; k < M; k++) {
        const v = dv.getFloat32(poseAt + 4 * k, true);
        if (!Number.isFinite(v)) fail('NON_FINITE', poseAt + 4 * k, 'initial_pose[' + k + '] is not finite');
        initialPose[k] = v;
      }
    }
    return {
      version_major: major,
      version_minor: minor,
      profile,
      pose_masked: poseMasked,
      columns_sorted: columnsSorted,
      index_bits: bits,
      rate_num: num,
      rate_den: den,
      frame_rate: num / den,
      frame_count: n,
      source_dofs: M,
      coded_dofs: m,
      fdf: F,
      segment_frames: nd,
      column_order: columnOrder,
      initial_pose: initialPose,
    };
  }

  // ---------------------------------------------------------------- skel (section 6)
  const CHANNEL_KINDS = ['Xposition', 'Yposition', 'Zposition', 'Xrotation', 'Yrotation', 'Zrotation'];
  const ACCLAIM_CHANNELS = ['tx', 'ty', 'tz', 'rx', 'ry', 'rz'];
  const AXIS_ORDERS = ['XYZ', 'XZY', 'YXZ', 'YZX', 'ZXY', 'ZYX'];

  // Mirrors src/container/skel.rs: a cursor that fails with BAD_SKELETON at the
  // offset where the payload runs out; fields checked in layout order.
  function parseSkel(b, dv, base, len, M, limits) {
    const end = base + len;
    let p = base;
    const take = function (k) {
      if (end - p < k) fail('BAD_SKELETON', p, 'payload ends ' + (k - (end - p)) + ' bytes early');
      const at = p;
      p += k;
      return at;
    };
    const finite = function (what) {
      const at = take(4);
      const v = dv.getFloat32(at, true);
      if (!Number.isFinite(v)) fail('BAD_SKELETON', at, what + ' is not finite');
      return v;
    };
    const vec3 = function (what) {
      const x = finite(what), y = finite(what), z = finite(what);
      return [x, y, z];
    };
    let at = take(1);
    const convention = b[at];
    if (convention > 1) fail('BAD_SKELETON', at, 'convention must be 0 (BVH) or 1 (Acclaim)');
    at = take(1);
    if (b[at] > 1) fail('BAD_SKELETON', at, 'angle_unit must be 0 (degrees) or 1 (radians)');
    const degrees = b[at] === 0;
    at = take(2);
    const J = u16(b, at);
    if (J === 0) fail('BAD_SKELETON', at, 'joint_count must be at least 1');
    if (J > limits.max_joints) fail('LIMIT_EXCEEDED', at, 'joint_count ' + J + ' exceeds the limit ' + limits.max_joints);
    at = take(4);
    const cm = dv.getFloat32(at, true);
    let cmPerUnit = null;
    if (cm === 0) cmPerUnit = null; // +0.0 or -0.0: unknown
    // [R-SKEL-3]: a positive *normal* number (a subnormal would read as 0, "unknown",
    // on a reader that flushes subnormals to zero).
    else if (Number.isFinite(cm) && cm >= 1.1754943508222875e-38) cmPerUnit = cm;
    else fail('BAD_SKELETON', at, 'cm_per_unit must be 0 (unknown) or a positive normal finite number');
    const seenNames = new Set(); // [R-SKEL-5]
    const joints = [];
    const levels = [];
    const used = new Uint8Array(M);
    // fatal: reject what Rust's from_utf8 rejects; ignoreBOM: keep a leading U+FEFF
    // in the name, as Rust does, so names match the Rust side's byte for byte.
    const utf8 = typeof TextDecoder !== 'undefined' ? new TextDecoder('utf-8', { fatal: true, ignoreBOM: true }) : null;
    for (let index = 0; index < J; index++) {
      at = take(1);
      const nameLen = b[at];
      if (nameLen === 0) fail('BAD_SKELETON', at, 'joint name_len must be at least 1');
      const nameAt = take(nameLen);
      let name;
      try {
        name = utf8 ? utf8.decode(b.subarray(nameAt, nameAt + nameLen)) : String.fromCharCode.apply(null, b.subarray(nameAt, nameAt + nameLen));
      } catch (e) {
        fail('BAD_SKELETON', at + 1, 'joint name is not UTF-8');
      }
      // Strict UTF-8 with the BOM kept: equal strings are equal bytes.
      if (seenNames.has(name)) fail('BAD_SKELETON', nameAt, 'joint name ' + JSON.stringify(name) + ' is used twice');
      seenNames.add(name);
      at = take(2);
      const parentRaw = u16(b, at);
      let parent;
      if (index === 0) {
        if (parentRaw !== 0xffff) fail('BAD_SKELETON', at, 'joint 0 must have parent 0xFFFF');
        parent = -1;
      } else if (parentRaw < index) parent = parentRaw;
      else fail('BAD_SKELETON', at, 'parent of joint ' + index + ' must be an earlier joint');
      const offset = vec3('joint offset');
      const axis = vec3('joint axis');
      at = take(1);
      const axisOrder = b[at];
      if (axisOrder > 5) fail('BAD_SKELETON', at, 'axis_order must be 0..5');
      at = take(1);
      const level = b[at];
      if (level < 1 || level > 5) fail('BAD_SKELETON', at, 'level must be 1..5');
      at = take(1);
      let endSite = null;
      if (b[at] === 1) endSite = vec3('end site');
      else if (b[at] !== 0) fail('BAD_SKELETON', at, 'has_end_site must be 0 or 1');
      at = take(1);
      const c = b[at];
      if (c > 6) fail('BAD_SKELETON', at, 'channel_count must be at most 6');
      const channels = [];
      let kinds = 0; // [R-SKEL-6]: one channel per kind and joint
      for (let i = 0; i < c; i++) {
        at = take(1);
        const kind = b[at];
        if (kind > 5) fail('BAD_SKELETON', at, 'channel kind must be 0..5');
        if (kinds & (1 << kind)) fail('BAD_SKELETON', at, 'channel kind ' + kind + ' appears twice in joint ' + index);
        kinds |= 1 << kind;
        at = take(2);
        const dof = u16(b, at);
        if (dof >= M || used[dof]) fail('BAD_SKELETON', at, 'channel DOF ' + dof + ' is out of range or already used');
        used[dof] = 1;
        channels.push({ kind, dof });
      }
      joints.push({ name, parent, offset, axis, axis_order: axisOrder, end_site: endSite, channels });
      levels.push(level);
    }
    if (p !== end) fail('BAD_SKELETON', p, 'bytes left after the last joint record');
    return { convention: convention === 0 ? 'bvh' : 'acclaim', degrees, cm_per_unit: cmPerUnit, joints, levels };
  }

  // ---------------------------------------------------------------- SEGM (section 5)
  // A Float32Array that grows with the frames actually decoded, so that a header
  // claiming many frames costs nothing until segments carrying them arrive
  // ([R-LIMIT-1]); its final size is n*M, bounded by max_decoded_bytes.
  function ensure(state, values) {
    if (state.out.length >= values) return;
    let cap = Math.max(state.out.length * 2, 1024);
    if (cap > state.total) cap = state.total;
    if (cap < values) cap = values;
    const next = new Float32Array(cap);
    next.set(state.out);
    state.out = next;
  }

  function checkFinite(dv, at, count, what) {
    for (let i = 0; i < count; i++) {
      if (!Number.isFinite(dv.getFloat32(at + 4 * i, true))) fail('NON_FINITE', at + 4 * i, what + ' is not finite');
    }
  }

  function checkIndices(b, at, count, w, L) {
    if (w === 1) {
      for (let i = 0; i < count; i++) if (b[at + i] >= L) fail('INDEX_OUT_OF_RANGE', at + i, 'index ' + b[at + i] + ' is not below table_len ' + L);
    } else {
      for (let i = 0; i < count; i++) {
        const v = u16(b, at + 2 * i);
        if (v >= L) fail('INDEX_OUT_OF_RANGE', at + 2 * i, 'index ' + v + ' is not below table_len ' + L);
      }
    }
  }

  // Spec 5.3.5: decode the residuals of the predicted columns, rows x c (row by
  // row), checking [R-PRED-6..8]. `at` is the stream's absolute offset, `end` the
  // payload's end (= the chunk's crc field).
  function decodeResiduals(b, at, end, columns, rows) {
    const c = columns.length;
    const coded = [];
    for (let j = 0; j < c; j++) if (columns[j].model !== 0) coded.push(j);
    if (coded.length === 0) return { residuals: null, c };
    const x = [0, 0, 0, 0];
    for (let i = 0; i < 4; i++) {
      x[i] = u32(b, at + 4 * i);
      if (x[i] < 65536) fail('BAD_STREAM', at + 4 * i, 'rANS state ' + i + ' starts at ' + x[i] + ', below 2^16');
    }
    const wordsAt = at + 16;
    const nWords = (end - wordsAt) >> 1;
    let pos = 0;
    let short = false;
    const cums = coded.map((j) => models()[columns[j].model - 1]);
    const slots = coded.map((j) => slotTable(columns[j].model));
    // Grown a row at a time like the reference: memory keeps step with the rows
    // decoded, not with row_count * c claimed up front.
    let res = new Int32Array(Math.min(rows * c, Math.max(c, 4096)));
    function renorm(v) {
      if (v < 65536) {
        let w = 0;
        if (pos < nWords) w = u16(b, wordsAt + 2 * pos);
        else short = true;
        pos++;
        return v * 65536 + w;
      }
      return v;
    }
    for (let r = 0; r < rows; r++) {
      if (res.length < (r + 1) * c) {
        const next = new Int32Array(Math.min(rows * c, Math.max(res.length * 2, (r + 1) * c)));
        next.set(res);
        res = next;
      }
      const rowAt = r * c;
      for (let i = 0; i < coded.length; i++) {
        const si = i & 3;
        let v = x[si];
        const cum = cums[i];
        const slot = v & 0x7fff;
        const s = slots[i][slot];
        const lo = cum[s];
        v = renorm((cum[s + 1] - lo) * (v >>> 15) + slot - lo);
        let q;
        if (s <= 30) {
          q = s & 1 ? -((s + 1) >> 1) : s >> 1;
        } else {
          const L = 4 + ((s - 31) >> 1);
          let raw;
          if (L <= 16) {
            raw = v & ((1 << L) - 1);
            v = renorm(v >>> L);
          } else {
            const low = v & 0xffff;
            v = renorm(v >>> 16);
            const hb = L - 16;
            const high = v & ((1 << hb) - 1);
            v = renorm(v >>> hb);
            raw = low | (high << 16);
          }
          const a = 2 ** L + raw;
          q = (s - 31) & 1 ? -a : a;
        }
        x[si] = v;
        res[rowAt + coded[i]] = q;
      }
      if (short) fail('BAD_STREAM', end, 'rANS stream ends before the last residual');
    }
    if (pos !== nWords) fail('BAD_STREAM', wordsAt + 2 * pos, (2 * (nWords - pos)) + ' bytes of rANS stream left after the last residual');
    for (let i = 0; i < 4; i++) {
      if (x[i] !== 65536) fail('BAD_STREAM', at + 4 * i, 'rANS state ' + i + ' ends at ' + x[i] + ', not 2^16: the stream does not decode to these residuals');
    }
    return { residuals: res, c };
  }

  // Spec 5.4.4: the mode-3 stream is read MSB first. `peekBits` gives the k <= 25
  // bits from bit `pos` of the stream at `at` as an unsigned number, with zeros past
  // `end`: a caller compares pos + length with the stream's bit count before it
  // uses them (a code read from the zeros is only accepted if it fits, and a prefix
  // code that does not fit is exactly "a bit needed after the last byte").
  function peekBits(b, at, end, pos, k) {
    const i = at + Math.floor(pos / 8);
    if (i + 3 < end) return (((b[i] << 24) | (b[i + 1] << 16) | (b[i + 2] << 8) | b[i + 3]) << (pos & 7)) >>> (32 - k);
    const v = (((i < end ? b[i] : 0) << 24) | ((i + 1 < end ? b[i + 1] : 0) << 16) | ((i + 2 < end ? b[i + 2] : 0) << 8) | (i + 3 < end ? b[i + 3] : 0)) >>> 0;
    return (v << (pos & 7)) >>> (32 - k);
  }

  // Spec 5.3.4: symbol s <= 70 (escapes with their raw value R) to residual q.
  function residualOf(s, raw) {
    if (s <= 30) return s & 1 ? -((s + 1) >> 1) : s >> 1;
    const a = 2 ** (4 + ((s - 31) >> 1)) + raw;
    return (s - 31) & 1 ? -a : a;
  }

  // Spec 5.4.5 steps 4-5, the checking pass over the whole mode-3 stream: the coded
  // columns in increasing j, each read whole (column-major), then the padding and
  // the bytes after it. It keeps no residual; it returns the bit position where each
  // column starts (-1 for model 0), from which prefixRows decodes the rows again in
  // row order with O(c) state (spec 5.4.4, informative, and 7.2).
  function checkPrefixStream(b, at, end, columns, rows) {
    const nbits = (end - at) * 8;
    const starts = new Float64Array(columns.length).fill(-1);
    let pos = 0;
    for (let j = 0; j < columns.length; j++) {
      if (columns[j].model === 0) continue;
      starts[j] = pos;
      const code = prefixCode(columns[j].model);
      let t = 0;
      while (t < rows) {
        const s = code.sym[peekBits(b, at, end, pos, PFX_MAX_LEN)];
        const l = code.len[s];
        if (pos + l > nbits) fail('BAD_STREAM', end, 'prefix-coded stream ends inside a code (predicted column ' + j + ', row ' + t + ')');
        if (s <= 70) {
          const E = s >= 31 ? 4 + ((s - 31) >> 1) : 0;
          if (pos + l + E > nbits) fail('BAD_STREAM', end, 'prefix-coded stream ends inside the raw bits of an escape (predicted column ' + j + ', row ' + t + ')');
          pos += l + E;
          t += 1;
        } else {
          const n = 1 << (s - 70);
          // [R-PFX-2]: at the byte holding the first bit of the run's code.
          if (t + n > rows) fail('BAD_STREAM', at + Math.floor(pos / 8), 'a run of ' + n + ' zeros at row ' + t + ' of predicted column ' + j + ' runs past the last row (' + rows + ' rows)');
          pos += l;
          t += n;
        }
      }
    }
    // [R-PFX-4]: zero padding bits in the last byte, then no byte after it.
    const last = Math.floor(pos / 8);
    if (pos & 7 && (b[at + last] & (0xff >> (pos & 7))) !== 0) fail('BAD_STREAM', at + last, 'padding bits after the last code are not zero');
    const used = Math.ceil(pos / 8);
    if (at + used < end) fail('BAD_STREAM', at + used, (end - at - used) + ' bytes of prefix-coded stream left after the last column');
    return starts;
  }

  // The second pass over a checked mode-3 stream: row by row, one bit position and
  // one pending run of zeros per column. `next()` returns row t's residuals (in a
  // buffer it reuses), for t = 0, 1, ... in turn. No check is repeated: the first
  // pass read these very bits.
  function prefixRows(b, at, end, columns, starts) {
    const c = columns.length;
    const pos = Float64Array.from(starts);
    const pending = new Int32Array(c);
    const codes = columns.map((col) => (col.model === 0 ? null : prefixCode(col.model)));
    const q = new Int32Array(c);
    return function next() {
      for (let j = 0; j < c; j++) {
        const code = codes[j];
        if (code === null) continue; // model 0: q stays 0
        if (pending[j] > 0) {
          pending[j]--;
          q[j] = 0;
          continue;
        }
        const s = code.sym[peekBits(b, at, end, pos[j], PFX_MAX_LEN)];
        pos[j] += code.len[s];
        if (s <= 70) {
          let raw = 0;
          if (s >= 31) {
            const E = 4 + ((s - 31) >> 1);
            raw = peekBits(b, at, end, pos[j], E);
            pos[j] += E;
          }
          q[j] = residualOf(s, raw);
        } else {
          pending[j] = (1 << (s - 70)) - 1; // this row is the run's first zero
          q[j] = 0;
        }
      }
      return q;
    };
  }

  // Validate one SEGM payload in the spec's order (section 5, "Order of the SEGM
  // checks"; decoder.rs plan_segment), then reconstruct its rows into state.out.
  function segment(st, b, dv, chunkAt, base, len) {
    const h = st.header;
    const n = h.frame_count, nd = h.segment_frames, m = h.coded_dofs, F = h.fdf, M = h.source_dofs;
    const w = (h.index_bits + 7) >> 3;
    if (len < SEGM_FIXED) fail('BAD_LENGTH', base, 'SEGM payload is ' + len + ' bytes, at least 12 needed');
    const firstFrame = u32(b, base);
    const rows = u16(b, base + 4);
    const mode = b[base + 6], flags = b[base + 7];
    const L = u32(b, base + 8);
    if (firstFrame !== st.nextFrame || firstFrame >= n) {
      fail('SEGMENT_ORDER', base, 'segment first_frame is ' + firstFrame + ', expected ' + st.nextFrame + ' (of ' + n + ' frames)');
    }
    const wantRows = Math.min(nd, n - firstFrame);
    if (rows !== wantRows) fail('BAD_ROW_COUNT', base + 4, 'row_count is ' + rows + ', expected ' + wantRows);
    if (mode > 3) fail('UNKNOWN_CODING_MODE', base + 6, 'coding mode ' + mode + ' is not defined in SIB 1.4 (0 dense, 1 sparse, 2 predictive, 3 predictive with prefix codes)');
    if ((flags & ~1) !== 0) fail('BAD_FIELD', base + 7, 'segment flags set reserved bits');
    if (L > 2 ** h.index_bits) fail('BAD_TABLE_LEN', base + 8, 'table_len ' + L + ' exceeds 2^' + h.index_bits);
    if (mode >= 2 && L !== 0) fail('BAD_TABLE_LEN', base + 8, 'a predictive segment has no table; table_len is ' + L + ', must be 0');
    const anchored = (flags & 1) === 1;
    const a4m = anchored ? 4 * m : 0;
    const c = m - F;
    if (mode === 0) {
      const want = SEGM_FIXED + a4m + 4 * L + rows * (4 * F + w * c);
      if (len !== want) fail('BAD_LENGTH', base, 'dense SEGM payload is ' + len + ' bytes, its fields say ' + want);
    } else if (mode === 1) {
      const least = SEGM_FIXED + a4m + 4 * L + rows * ((m + 7) >> 3);
      if (len < least) fail('BAD_LENGTH', base, 'sparse SEGM payload is ' + len + ' bytes, at least ' + least + ' needed');
    } else {
      const least = SEGM_FIXED + a4m + 3 * c + 4 * rows * F;
      if (len < least) fail('BAD_LENGTH', base, 'predictive SEGM payload is ' + len + ' bytes, at least ' + least + ' needed');
    }
    let p = base + SEGM_FIXED;
    const anchorAt = anchored ? p : -1;
    if (anchored) {
      checkFinite(dv, p, m, 'anchor');
      p += 4 * m;
    }
    const tableAt = p;
    checkFinite(dv, p, L, 'table entry');
    const table = new Float32Array(L);
    for (let i = 0; i < L; i++) table[i] = dv.getFloat32(tableAt + 4 * i, true);
    p += 4 * L;
    const dataAt = p;
    const end = base + len;
    const cols = h.column_order;

    // Validation of the rows, before any frame of the segment is output. Modes 2
    // and 3 share everything but the stream (spec 5.4): mode 2 keeps the decoded
    // residuals (`residuals`, rows x c), mode 3 only where each column's bits start
    // (`prefixStarts`) and decodes them again while reconstructing.
    let columns = null, floatsAt = 0, residuals = null, prefixStarts = null, streamAt = 0;
    if (mode === 0) {
      const rowLen = 4 * F + w * c;
      for (let r = 0; r < rows; r++) {
        const rowAt = dataAt + r * rowLen;
        checkFinite(dv, rowAt, F, 'float column');
        checkIndices(b, rowAt + 4 * F, c, w, L);
      }
    } else if (mode === 1) {
      const maskLen = (m + 7) >> 3;
      let q = dataAt;
      for (let r = 0; r < rows; r++) {
        if (end - q < maskLen) fail('BAD_LENGTH', base, 'a sparse row runs past the end of the payload');
        if (m % 8 !== 0 && b[q + maskLen - 1] >> (m % 8) !== 0) fail('BAD_FIELD', q, 'row mask padding bits are not zero');
        let pf = 0, pi = 0;
        for (let j = 0; j < m; j++) {
          if ((b[q + (j >> 3)] >> (j & 7)) & 1) {
            if (j < F) pf++;
            else pi++;
          }
        }
        const need = 4 * pf + w * pi;
        q += maskLen;
        if (end - q < need) fail('BAD_LENGTH', base, 'a sparse row runs past the end of the payload');
        checkFinite(dv, q, pf, 'float column');
        checkIndices(b, q + 4 * pf, pi, w, L);
        q += need;
      }
      if (q !== end) fail('BAD_LENGTH', q, (end - q) + ' bytes left after the last sparse row');
    } else {
      columns = [];
      for (let j = 0; j < c; j++) {
        const at = dataAt + 3 * j;
        if (b[at + 1] > 2) fail('BAD_FIELD', at + 1, 'predictor ' + b[at + 1] + ' is not defined (0, 1, 2)');
        if (b[at + 2] > 240) fail('BAD_FIELD', at + 2, 'model ' + b[at + 2] + ' is not defined (0..=240)');
        columns.push({ step: STEPS[b[at]], predictor: b[at + 1], model: b[at + 2] });
      }
      floatsAt = dataAt + 3 * c;
      checkFinite(dv, floatsAt, rows * F, 'float column');
      streamAt = floatsAt + 4 * rows * F;
      const S = end - streamAt;
      const hasStream = columns.some((col) => col.model !== 0);
      if (mode === 2) {
        const ok = hasStream ? S >= 16 && (S - 16) % 2 === 0 : S === 0;
        if (!ok) fail('BAD_LENGTH', base, 'predictive stream is ' + S + ' bytes; it must be empty without models, else 16 plus an even count');
        residuals = decodeResiduals(b, streamAt, end, columns, rows).residuals;
      } else {
        // [R-PFX-1]
        const ok = hasStream ? S >= 1 : S === 0;
        if (!ok) fail('BAD_LENGTH', base, 'prefix-coded stream is ' + S + ' bytes; it must be empty without models, else at least 1');
        if (hasStream) prefixStarts = checkPrefixStream(b, streamAt, end, columns, rows);
      }
    }

    // Reconstruction (section 7.1). The pose is a Float32Array, so every store rounds
    // to binary32 once; the rows are written straight into the output, and if the
    // segment overflows ([R-DEC-2]) the whole decode fails, so none of them is ever
    // returned.
    const pose = st.pose;
    if (anchored) for (let j = 0; j < m; j++) pose[cols[j]] = dv.getFloat32(anchorAt + 4 * j, true);
    ensure(st, (firstFrame + rows) * M);
    const out = st.out;
    let o = firstFrame * M;
    if (mode === 0) {
      const rowLen = 4 * F + w * c;
      for (let r = 0; r < rows; r++) {
        const rowAt = dataAt + r * rowLen;
        for (let j = 0; j < F; j++) pose[cols[j]] = pose[cols[j]] + dv.getFloat32(rowAt + 4 * j, true);
        const ia = rowAt + 4 * F;
        if (w === 1) for (let j = F; j < m; j++) pose[cols[j]] = pose[cols[j]] + table[b[ia + j - F]];
        else for (let j = F; j < m; j++) pose[cols[j]] = pose[cols[j]] + table[u16(b, ia + 2 * (j - F))];
        out.set(pose, o);
        o += M;
      }
    } else if (mode === 1) {
      const maskLen = (m + 7) >> 3;
      let q = dataAt;
      for (let r = 0; r < rows; r++) {
        const mask = q;
        q += maskLen;
        for (let j = 0; j < m; j++) {
          if (((b[mask + (j >> 3)] >> (j & 7)) & 1) === 0) continue; // dropped: unchanged, not +0.0
          let v;
          if (j < F) {
            v = dv.getFloat32(q, true);
            q += 4;
          } else if (w === 1) {
            v = table[b[q]];
            q += 1;
          } else {
            v = table[u16(b, q)];
            q += 2;
          }
          pose[cols[j]] = pose[cols[j]] + v;
        }
        out.set(pose, o);
        o += M;
      }
    } else {
      // P2 := P1 at the segment's first row (spec 5.3.2).
      const prev = new Float32Array(c);
      for (let j = 0; j < c; j++) prev[j] = pose[cols[F + j]];
      const fr = Math.fround;
      // Row r's residuals, c of them: a view into mode 2's residuals, the next row
      // of a mode-3 stream, or zeros when no column has a model.
      const zeros = new Int32Array(c);
      const nextPrefixRow = prefixStarts ? prefixRows(b, streamAt, end, columns, prefixStarts) : null;
      for (let r = 0; r < rows; r++) {
        const rowQ = residuals ? residuals.subarray(r * c, r * c + c) : nextPrefixRow ? nextPrefixRow() : zeros;
        const fa = floatsAt + 4 * r * F;
        for (let j = 0; j < F; j++) pose[cols[j]] = pose[cols[j]] + dv.getFloat32(fa + 4 * j, true);
        for (let j = 0; j < c; j++) {
          const col = columns[j];
          const k = cols[F + j];
          const qs = fr(rowQ[j] * col.step);
          const p1 = pose[k];
          let pred;
          if (col.predictor === 0) pred = p1;
          else if (col.predictor === 1) pred = fr(p1 + fr(fr(p1 - prev[j]) * 0.5));
          else pred = fr(p1 + fr(p1 - prev[j]));
          prev[j] = p1;
          pose[k] = pred + qs;
        }
        out.set(pose, o);
        o += M;
      }
    }
    for (let j = 0; j < m; j++) {
      if (!Number.isFinite(pose[cols[j]])) fail('OVERFLOW', chunkAt, 'a reconstructed value is not finite');
    }
    st.nextFrame = firstFrame + rows;
  }

  // ---------------------------------------------------------------- the file (3, 7)
  /**
   * Decode a whole SIB file.
   * @param {Uint8Array|ArrayBuffer} input the file bytes (untrusted)
   * @param {{limits?: object}} [options] limits override spec section 8's defaults
   * @returns {{header: object, skeleton: object|null, frames: Float32Array, ancillary: Array}}
   *   frames: n*M binary32 values, frame by frame, source DOF order.
   * @throws {SibError} with .code (spec name), .number and .offset on any rejection.
   */
  function decodeSib(input, options) {
    const b = input instanceof Uint8Array ? input : new Uint8Array(input);
    const limits = Object.assign({}, DEFAULT_LIMITS, (options && options.limits) || {});
    const len = b.length;
    const dv = new DataView(b.buffer, b.byteOffset, b.byteLength);
    for (let i = 0; i < 8 && i < len; i++) if (b[i] !== SIGNATURE[i]) fail('BAD_SIGNATURE', 0, 'not a SIB file (signature mismatch)');
    if (len < 8) fail('TRUNCATED', len, 'input ends inside the signature');
    let pos = 8;
    let st = null; // null until HEAD
    let done = false;
    const ancillary = [];
    for (;;) {
      if (pos === len) {
        if (done) break;
        fail('TRUNCATED', len, 'input ends before the DONE chunk');
      }
      if (done) fail('TRAILING_DATA', pos, 'bytes after the DONE chunk');
      // [R-ORDER-7] 1-5: framing, type letters, length limit, presence, CRC.
      if (len - pos < 8) fail('TRUNCATED', len, 'input ends inside a chunk');
      const length = u32(b, pos);
      for (let i = 4; i < 8; i++) if (!isLetter(b[pos + i])) fail('BAD_CHUNK_TYPE', pos + 4, 'chunk type is not four ASCII letters');
      if (length > limits.max_chunk_bytes) fail('LIMIT_EXCEEDED', pos, 'chunk length ' + length + ' exceeds the limit of ' + limits.max_chunk_bytes + ' bytes');
      if (len - pos - 8 < length + 4) fail('TRUNCATED', len, 'input ends inside a chunk');
      const payloadAt = pos + 8;
      const crcAt = payloadAt + length;
      if (crc32(b, pos + 4, crcAt) !== u32(b, crcAt)) fail('BAD_CRC', crcAt, 'chunk CRC does not match');
      const type = typeName(b, pos + 4);
      if (st === null) {
        if (type !== 'HEAD') fail('MISSING_HEADER', pos, 'first chunk is ' + JSON.stringify(type) + ', not HEAD');
        const header = parseHead(b, dv, payloadAt, length, limits);
        const M = header.source_dofs;
        st = {
          header,
          skeleton: null,
          seenSegment: false,
          pose: Float32Array.from(header.initial_pose),
          nextFrame: 1,
          total: header.frame_count * M,
          out: new Float32Array(0),
        };
        ensure(st, M);
        st.out.set(header.initial_pose, 0);
      } else if (type === 'HEAD') {
        fail('DUPLICATE_HEADER', pos, 'a second HEAD chunk');
      } else if (type === 'skel') {
        if (st.seenSegment || st.skeleton) fail('CHUNK_ORDER', pos, 'skel must come once, before the first SEGM');
        st.skeleton = parseSkel(b, dv, payloadAt, length, st.header.source_dofs, limits);
      } else if (type === 'SEGM') {
        st.seenSegment = true;
        segment(st, b, dv, pos, payloadAt, length);
      } else if (type === 'DONE') {
        if (length !== 0) fail('BAD_FIELD', payloadAt, 'DONE payload must be empty');
        if (st.nextFrame < st.header.frame_count) fail('FRAME_COUNT', pos, 'DONE after ' + st.nextFrame + ' of ' + st.header.frame_count + ' frames');
        done = true;
      } else if (b[pos + 4] <= 0x5a) {
        fail('UNKNOWN_CRITICAL_CHUNK', pos, 'unknown critical chunk ' + JSON.stringify(type));
      } else {
        ancillary.push({ type, offset: pos, length }); // [R-ORDER-4]: skipped after its CRC
      }
      pos = crcAt + 4;
    }
    const frames = st.out.length === st.total ? st.out : st.out.slice(0, st.total);
    return { header: st.header, skeleton: st.skeleton, frames, ancillary };
  }

  // ---------------------------------------------------------------- compact files (spec 14)
  // A compact file (SIB 1.5) is decoded as its expansion, the SIB 1.4 file it stands
  // for. This reader parses the compact file up to its first fault, builds the
  // expansion of everything before it with a table of where each byte came from
  // (14.6's offset map), and decodes that with `decodeSib`. 14.6's order of checks
  // decides between the two faults: an error the expansion shows before its end came
  // first (HEAD, or an earlier segment); one at its end only means that the
  // expansion stops there, so the compact fault stands.
  const COMPACT_MAGIC = [0x8a, 0x53, 0x49, 0x63];
  function isCompact(b) {
    return b.length >= 4 && COMPACT_MAGIC.every((v, i) => b[i] === v);
  }

  function expandCompact(c, end) {
    const out = [];
    const spans = []; // [expansion offset, length, compact offset, copied]
    function put(bytes, from, copied) {
      spans.push([out.length, bytes.length, from, copied]);
      for (const x of bytes) out.push(x);
    }
    function le(v, n) {
      const r = [];
      for (let i = 0; i < n; i++) r.push(Math.floor(v / 2 ** (8 * i)) & 0xff);
      return r;
    }
    function chunk(type, frameFrom, crcFrom, body) {
      const start = out.length;
      put([0, 0, 0, 0], frameFrom, false);
      put(Array.from(type, (ch) => ch.charCodeAt(0)), frameFrom, false);
      body();
      const n = out.length - start - 8;
      le(n, 4).forEach((x, i) => (out[start + i] = x));
      put(le(crc32(out, start + 4, out.length), 4), crcFrom, false);
    }
    let pos = 4;
    // 14.2 [R-CMP-3]: a varint ending before `limit`; null if the bytes end inside it.
    function uvBefore(limit, bound) {
      const start = pos;
      let v = 0;
      for (let i = 0; i < 5; i++) {
        if (pos >= limit) return null;
        const byte = c[pos++];
        v += (byte & 0x7f) * 2 ** (7 * i);
        if (byte < 0x80) {
          if ((i > 0 && byte === 0) || v > 0xffffffff || v > bound) fail('BAD_FIELD', start, 'varint not in its shortest form or above ' + bound);
          return v;
        }
      }
      fail('BAD_FIELD', start, 'varint longer than 5 bytes');
    }
    function uv(bound) {
      const at = pos;
      const v = uvBefore(end, bound);
      if (v === null) fail('TRUNCATED', end, 'the compact header ends inside a varint');
      return [at, v];
    }
    function take(n) {
      if (end - pos < n) fail('TRUNCATED', end, 'the compact header ends inside a field');
      pos += n;
      return [pos - n, Array.from(c.subarray(pos - n, pos))];
    }
    function gapMask(count, bits) {
      const mask = new Array(Math.ceil(bits / 8)).fill(0);
      let next = 0;
      for (let i = 0; i < count; i++) {
        const [at, gap] = uv(0xffffffff);
        const k = next + gap;
        if (k >= bits) fail('BAD_FIELD', at, 'gap list index ' + k + ' not below ' + bits);
        mask[k >> 3] |= 1 << (k & 7);
        next = k + 1;
      }
      return mask;
    }
    function ones(mask, bits) {
      let n = 0;
      for (let k = 0; k < bits; k++) n += (mask[k >> 3] >> (k & 7)) & 1;
      return n;
    }
    const form = take(1)[1][0];
    const poseForm = (form >> 3) & 3;
    if (form & 0x80 || poseForm === 3) fail('BAD_FIELD', 4, 'form: bit 7 set or pose form 3');
    const indexed = (form & 0x20) !== 0;
    const b = indexed ? uv(255) : [4, 8];
    const rateNum = uv(0xffffffff);
    const rateDen = form & 0x40 ? uv(0xffffffff) : [rateNum[0], 1];
    const n = uv(0xffffffff);
    const M = uv(65535);
    const listed = form & 0x02 ? uv(M[1]) : null;
    const F = indexed ? uv(65535) : [4, 0];
    const nd = uv(65535);
    let maskFrom, maskCopied, dofMask;
    if (listed) {
      [maskFrom, maskCopied, dofMask] = [listed[0], false, gapMask(listed[1], M[1])];
    } else {
      const [at, mask] = take(Math.ceil(M[1] / 8));
      [maskFrom, maskCopied, dofMask] = [at, true, mask];
    }
    const m = ones(dofMask, M[1]);
    const order = [];
    if (form & 0x04) for (let j = 0; j < m; j++) order.push(uv(65535));
    const pose = [];
    let stored = M[1];
    if (poseForm === 1) {
      const [at, mask] = take(Math.ceil(M[1] / 8));
      pose.push([mask, at, true]);
      stored = ones(mask, M[1]);
    } else if (poseForm === 2) {
      const [at, p] = uv(M[1]);
      pose.push([gapMask(p, M[1]), at, false]);
      stored = p;
    }
    const [valuesAt, values] = take(4 * stored);
    pose.push([values, valuesAt, true]);

    put(SIGNATURE, 0, false);
    const profile = (form & 1) | (form & 0x04 ? 0 : 0x40) | (poseForm ? 0x80 : 0);
    chunk('HEAD', 4, 4, function () {
      put([1, 4, profile], 4, false);
      put([b[1]], b[0], false);
      put(le(rateNum[1], 4), rateNum[0], false);
      put(le(rateDen[1], 4), rateDen[0], false);
      put(le(n[1], 4), n[0], false);
      put(le(M[1], 2), M[0], false);
      put(le(m, 2), listed ? listed[0] : maskFrom, false);
      put(le(F[1], 2), F[0], false);
      put(le(nd[1], 2), nd[0], false);
      put(dofMask, maskFrom, maskCopied);
      for (const [at, k] of order) put(le(k, 2), at, false);
      for (const [bytes, at, copied] of pose) put(bytes, at, copied);
    });
    const result = { bytes: null, spans, fault: null };
    const count = n[1] >= 2 && nd[1] >= 1 ? Math.ceil((n[1] - 1) / nd[1]) : 0;
    try {
      for (let s = 0; s < count; s++) {
        const s0 = pos;
        let len;
        if (s + 1 === count) {
          if (pos === end) fail('TRUNCATED', end, 'the last segment is empty');
          len = end - pos;
        } else {
          len = uv(0xffffffff)[1];
          if (len === 0 || len > end - pos) fail('BAD_LENGTH', s0, 'segment length 0 or past the CRC');
        }
        const segEnd = pos + len;
        const mfAt = pos++;
        const mf = c[mfAt];
        const mode = mf & 0x0f;
        let table = [mfAt, 0];
        if (mode <= 1) {
          const at = pos;
          const v = uvBefore(segEnd, 0xffffffff);
          if (v === null) fail('BAD_LENGTH', s0, 'the segment ends inside table_len');
          table = [at, v];
        }
        const first = 1 + s * nd[1];
        const rows = Math.min(nd[1], n[1] - first);
        const bodyAt = pos;
        chunk('SEGM', s0, segEnd, function () {
          put(le(first, 4), s0, false);
          put(le(rows, 2), s0, false);
          put([mode, mf >> 4], mfAt, false);
          put(le(table[1], 4), table[0], false);
          put(Array.from(c.subarray(bodyAt, segEnd)), bodyAt, true);
        });
        pos = segEnd;
      }
      if (pos !== end) fail('TRAILING_DATA', pos, 'bytes before the CRC after the last field');
      chunk('DONE', end, end, function () {});
    } catch (e) {
      if (!(e instanceof SibError)) throw e;
      result.fault = e;
    }
    result.bytes = Uint8Array.from(out);
    return result;
  }

  function compactOffset(spans, o) {
    let lo = 0, hi = spans.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (spans[mid][0] <= o) lo = mid + 1;
      else hi = mid;
    }
    if (lo === 0) return 0;
    const [at, len, from, copied] = spans[lo - 1];
    return copied && o < at + len ? from + (o - at) : from;
  }

  /** Decode a SIB 1.x or a compact file (spec 14.1: by its first 4 bytes). */
  function decode(input, options) {
    const b = input instanceof Uint8Array ? input : new Uint8Array(input);
    if (!isCompact(b)) {
      // A proper prefix of the compact magic is a proper prefix of SIB's signature too.
      return decodeSib(b, options);
    }
    if (b.length < 9) fail('TRUNCATED', b.length, 'a compact file has at least 9 bytes');
    const end = b.length - 4;
    if (crc32(b, 0, end) !== u32(b, end)) fail('BAD_CRC', end, 'the compact CRC-32 does not match');
    const x = expandCompact(b, end);
    try {
      const r = decodeSib(x.bytes, options);
      if (x.fault) throw x.fault; // not reached: an expansion without DONE fails
      return Object.assign(r, { container: 'compact', expansion: x.bytes });
    } catch (e) {
      if (!(e instanceof SibError) || e === x.fault) throw e;
      if (x.fault && e.offset >= x.bytes.length) throw x.fault;
      throw new SibError(e.code, compactOffset(x.spans, e.offset), e.detail);
    }
  }

  /** Decode without throwing: {ok: true, ...result} or {ok: false, error}. */
  function tryDecode(input, options) {
    try {
      return Object.assign({ ok: true }, decode(input, options));
    } catch (e) {
      if (e instanceof SibError) return { ok: false, error: e };
      throw e; // a bug in this decoder, not a property of the input
    }
  }

  // ---------------------------------------------------------------- kinematics
  // World positions from a decoded skeleton, following src/kinematics.rs exactly
  // (spec 6 conventions). Matrices are row-major 3x3 arrays acting on column vectors.
  //
  // Acclaim: C from the bone's axis angles applied in written order; DOF rotations
  //   applied in listed order (first listed first); local L = C R C^-1; world
  //   M = M_parent L; the root at offset (position) + translations; each bone end at
  //   p_parent + M offset.
  // BVH: rotations compose in listed order, first listed outermost (L = R1 R2 R3);
  //   world W = W_parent L; a joint at p_parent + W_parent (offset + translations);
  //   End Sites at p_joint + W_joint end_site, after all joints.
  function rot(axis, rad) {
    const s = Math.sin(rad), c = Math.cos(rad);
    if (axis === 0) return [1, 0, 0, 0, c, -s, 0, s, c];
    if (axis === 1) return [c, 0, s, 0, 1, 0, -s, 0, c];
    return [c, -s, 0, s, c, 0, 0, 0, 1];
  }
  function mul(a, b) {
    const m = new Array(9);
    for (let i = 0; i < 3; i++) {
      for (let j = 0; j < 3; j++) m[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    }
    return m;
  }
  function apply(m, v) {
    return [m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2], m[6] * v[0] + m[7] * v[1] + m[8] * v[2]];
  }
  function transpose(m) {
    return [m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]];
  }
  const IDENTITY = [1, 0, 0, 0, 1, 0, 0, 0, 1];
  const ORDER_AXES = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];

  /**
   * Forward kinematics for a skeleton as parseSkel returns it (or the same shape
   * given by a page's JSON). Returns {points: [{name, joint, parent}], compute(row)}
   * where compute(row) gives a Float64Array of 3 * points.length positions in file
   * units; `parent` is the point a segment is drawn from (-1 for the root).
   */
  // Accepts the decoder's skeleton shape and also the Rust crate's `Skeleton` as
  // serde writes it (convention "Acclaim"/"Bvh", axis_order "XYZ", channel kind
  // "Xrotation", parent null for the root), so a page can carry either.
  function kindCode(k) {
    return typeof k === 'number' ? k : CHANNEL_KINDS.indexOf(k);
  }
  function orderCode(o) {
    return typeof o === 'number' ? o : Math.max(0, AXIS_ORDERS.indexOf(o));
  }
  function kinematics(skel) {
    const conv = typeof skel.convention === 'string' ? skel.convention.toLowerCase() : skel.convention;
    const acclaim = conv === 'acclaim' || conv === 1;
    const toRad = skel.degrees === false ? 1 : Math.PI / 180;
    const joints = skel.joints.map(function (j, i) {
      const parent = j.parent === null || j.parent === undefined ? -1 : j.parent;
      if ((i === 0) !== (parent < 0) || parent >= i) throw new Error('unusable skeleton: joint ' + i + ' (' + j.name + ') has a bad parent');
      const rotations = [], translations = [];
      for (const ch of j.channels) {
        const kind = kindCode(ch.kind);
        if (!(kind >= 0 && kind <= 5)) throw new Error('unusable skeleton: joint ' + j.name + ' has a channel of kind ' + ch.kind);
        (kind >= 3 ? rotations : translations).push([kind % 3, ch.dof]);
      }
      let axis = null;
      if (acclaim) {
        let cm = IDENTITY;
        for (const a of ORDER_AXES[orderCode(j.axis_order)] || ORDER_AXES[0]) cm = mul(rot(a, (j.axis[a] * Math.PI) / 180), cm);
        if (cm.some((v, k) => v !== IDENTITY[k])) axis = [cm, transpose(cm)];
      }
      return { parent, offset: j.offset, axis, rotations, translations };
    });
    const points = skel.joints.map((j, i) => ({ name: j.name, joint: i, parent: joints[i].parent }));
    const ends = [];
    if (!acclaim) {
      skel.joints.forEach(function (j, i) {
        if (j.end_site) {
          ends.push([i, j.end_site]);
          points.push({ name: j.name + '.end', joint: i, parent: i });
        }
      });
    }
    const J = joints.length;
    function compute(row, out) {
      out = out || new Float64Array(3 * points.length);
      const R = new Array(J);
      for (let i = 0; i < J; i++) {
        const j = joints[i];
        let local = IDENTITY;
        for (const [axis, dof] of j.rotations) {
          const r = rot(axis, row[dof] * toRad);
          // Acclaim: first listed applied first (left-multiplied); BVH: outermost.
          local = acclaim ? mul(r, local) : mul(local, r);
        }
        if (j.axis && j.rotations.length) local = mul(mul(j.axis[0], local), j.axis[1]);
        const off = [j.offset[0], j.offset[1], j.offset[2]];
        for (const [axis, dof] of j.translations) off[axis] += row[dof];
        if (j.parent < 0) {
          R[i] = local;
          out[3 * i] = off[0];
          out[3 * i + 1] = off[1];
          out[3 * i + 2] = off[2];
        } else {
          const pr = R[j.parent];
          const world = mul(pr, local);
          const moved = apply(acclaim ? world : pr, off);
          out[3 * i] = out[3 * j.parent] + moved[0];
          out[3 * i + 1] = out[3 * j.parent + 1] + moved[1];
          out[3 * i + 2] = out[3 * j.parent + 2] + moved[2];
          R[i] = world;
        }
      }
      ends.forEach(function ([ji, e], k) {
        const v = apply(R[ji], e);
        const p = J + k;
        out[3 * p] = out[3 * ji] + v[0];
        out[3 * p + 1] = out[3 * ji + 1] + v[1];
        out[3 * p + 2] = out[3 * ji + 2] + v[2];
      });
      return out;
    }
    let dofCount = 0;
    for (const j of skel.joints) for (const ch of j.channels) dofCount = Math.max(dofCount, ch.dof + 1);
    return { points, compute, dofCount };
  }

  /** DOF display names `joint.channel` (spec 6), or `dofK` / `bapK` without skel. */
  function dofNames(header, skeleton) {
    const names = [];
    for (let k = 0; k < header.source_dofs; k++) names.push(header.profile === 1 ? 'bap' + (k + 1) : 'dof' + k);
    if (skeleton) {
      const spelling = skeleton.convention === 'acclaim' ? ACCLAIM_CHANNELS : CHANNEL_KINDS;
      for (const j of skeleton.joints) for (const ch of j.channels) names[ch.dof] = j.name + '.' + spelling[ch.kind];
    }
    return names;
  }

  return {
    decode,
    tryDecode,
    isCompact,
    SibError,
    CODES,
    DEFAULT_LIMITS,
    crc32,
    modelsCrc,
    prefixLengthsCrc,
    prefixCodeLengths: (id) => Uint8Array.from(prefixCode(id).len),
    stepOfCode: (k) => STEPS[k & 255],
    kinematics,
    dofNames,
    AXIS_ORDERS,
  };
});
