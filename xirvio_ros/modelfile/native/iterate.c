/*
 * Copyright 2026 xirvio_ros maintainers
 *
 * Licensed under the Apache License, Version 2.0 (the "License");
 * you may not use this file except in compliance with the License.
 * You may obtain a copy of the License at
 *
 *     http://www.apache.org/licenses/LICENSE-2.0
 *
 * Unless required by applicable law or agreed to in writing, software
 * distributed under the License is distributed on an "AS IS" BASIS,
 * WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
 * See the License for the specific language governing permissions and
 * limitations under the License.
 */

/*
 * G_T's refinement iterations in one pass over the weights per iteration (float32, one thread).
 *
 * The same arithmetic as PoseTransformer.refine in inference (xirvio_ros/model/transformer.py:
 * the fused self-attention, the folded cross-attention, FiLM, the erf GELU), written so that a
 * linear layer reads each weight row once for all the tokens of a block (up to BLOCK tokens;
 * torch's 3-row matrix products read them about three times as slowly). Everything is
 * row-major and contiguous; the caller (xirvio_ros/modelfile/native/__init__.py) owns every buffer.
 *
 * Pointer table `w` (weights, once per model):
 *   0 query.weight [D, Z + 6], 1 query.bias [D], 2 query_pos [S, D],
 *   3 norm.weight [D], 4 norm.bias [D], 5 head.weight [6, D], 6 head.bias [6],
 *   then per layer l at 7 + 13 l:
 *   +0 norm1.w, +1 norm1.b, +2 in_proj_weight [3D, D], +3 in_proj_bias [3D],
 *   +4 out_proj.weight [D, D], +5 out_proj.bias [D], +6 norm2.w, +7 norm2.b,
 *   +8 cross out_proj.bias [D], +9 norm3.w, +10 norm3.b, +11 ffn.0.weight [F, D],
 *   +12 ffn.0.bias [F], then ffn.3.weight [D, F] and ffn.3.bias [D] at 7 + 13 L + 2 l (+0, +1).
 * Pointer table `c` (per call, per layer l at 7 l, each [R, ...] over the R rows):
 *   +0 folded keys [R, K, D], +1 folded values [R, K, D], +2 offsets [R, K],
 *   +3 FiLM scale 1, +4 shift 1, +5 scale 2, +6 shift 2 (each [R, S, D]).
 * dims: D, F (hidden), H (heads), S (steps), Z (noise), L (layers), K (H times memory steps).
 */

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define BLOCK 4

/*
 * y[t][o] = b[o] + sum_k W[o][k] x[t][k] for N rows of x (stride in), two weight rows at a
 * time: each weight is read once for the N tokens.
 */
#define LINEAR_BLOCK(N) \
  static void linear_##N( \
    const float * restrict W, const float * restrict b, const float * restrict x, int in, \
    int out, float * restrict y) \
  { \
    int o = 0; \
    for (; o + 1 < out; o += 2) { \
      const float * restrict w0 = W + (size_t)o * in; \
      const float * restrict w1 = w0 + in; \
      float a0[N] = {0}, a1[N] = {0}; \
      for (int k = 0; k < in; ++k) { \
        const float u0 = w0[k], u1 = w1[k]; \
        for (int t = 0; t < N; ++t) { \
          a0[t] += u0 * x[t * in + k]; \
          a1[t] += u1 * x[t * in + k]; \
        } \
      } \
      for (int t = 0; t < N; ++t) { \
        y[t * out + o] = a0[t] + (b ? b[o] : 0.0f); \
        y[t * out + o + 1] = a1[t] + (b ? b[o + 1] : 0.0f); \
      } \
    } \
    for (; o < out; ++o) { \
      const float * restrict w0 = W + (size_t)o * in; \
      float a0[N] = {0}; \
      for (int k = 0; k < in; ++k) { \
        for (int t = 0; t < N; ++t) {a0[t] += w0[k] * x[t * in + k];} \
      } \
      for (int t = 0; t < N; ++t) {y[t * out + o] = a0[t] + (b ? b[o] : 0.0f);} \
    } \
  }

LINEAR_BLOCK(1)
LINEAR_BLOCK(2)
LINEAR_BLOCK(3)
LINEAR_BLOCK(4)

/* linear over T rows, BLOCK at a time (the last block with the rows left). */
static void linear(
  const float * W, const float * b, const float * x, int T, int in, int out, float * y)
{
  for (int t = 0; t < T; t += BLOCK) {
    const float * xt = x + (size_t)t * in;
    float * yt = y + (size_t)t * out;
    switch (T - t < BLOCK ? T - t : BLOCK) {
      case 1: linear_1(W, b, xt, in, out, yt); break;
      case 2: linear_2(W, b, xt, in, out, yt); break;
      case 3: linear_3(W, b, xt, in, out, yt); break;
      default: linear_4(W, b, xt, in, out, yt); break;
    }
  }
}

static void layer_norm(
  const float * x, const float * g, const float * b, int T, int D, float * y)
{
  for (int t = 0; t < T; ++t) {
    const float * xt = x + (size_t)t * D;
    float * yt = y + (size_t)t * D;
    float mean = 0.0f;
    for (int k = 0; k < D; ++k) {mean += xt[k];}
    mean /= (float)D;
    float var = 0.0f;
    for (int k = 0; k < D; ++k) {
      const float c = xt[k] - mean;
      var += c * c;
    }
    const float inv = 1.0f / sqrtf(var / (float)D + 1e-5f);
    for (int k = 0; k < D; ++k) {yt[k] = (xt[k] - mean) * inv * g[k] + b[k];}
  }
}

static void softmax(float * v, int n)
{
  float top = v[0];
  for (int j = 1; j < n; ++j) {top = v[j] > top ? v[j] : top;}
  float sum = 0.0f;
  for (int j = 0; j < n; ++j) {
    v[j] = expf(v[j] - top);
    sum += v[j];
  }
  const float inv = 1.0f / sum;
  for (int j = 0; j < n; ++j) {v[j] *= inv;}
}

/* x += a * scale + shift over n values. */
static void film_add(float * x, const float * a, const float * scale, const float * shift, int n)
{
  for (int k = 0; k < n; ++k) {x[k] += a[k] * scale[k] + shift[k];}
}

/* Self-attention of each row's S tokens: qkv [T, 3D] -> o [T, D] (before out_proj). */
static void self_attention(const float * qkv, int R, int S, int D, int H, float * o)
{
  const int dh = D / H;
  const float root = 1.0f / sqrtf((float)dh);
  float scores[64];
  for (int r = 0; r < R; ++r) {
    const float * base = qkv + (size_t)r * S * 3 * D;
    for (int n = 0; n < H; ++n) {
      for (int i = 0; i < S; ++i) {
        const float * q = base + (size_t)i * 3 * D + n * dh;
        for (int j = 0; j < S; ++j) {
          const float * k = base + (size_t)j * 3 * D + D + n * dh;
          float s = 0.0f;
          for (int e = 0; e < dh; ++e) {s += q[e] * root * k[e];}
          scores[j] = s;
        }
        softmax(scores, S);
        float * out = o + ((size_t)r * S + i) * D + n * dh;
        for (int e = 0; e < dh; ++e) {out[e] = 0.0f;}
        for (int j = 0; j < S; ++j) {
          const float * v = base + (size_t)j * 3 * D + 2 * D + n * dh;
          for (int e = 0; e < dh; ++e) {out[e] += scores[j] * v[e];}
        }
      }
    }
  }
}

/* Folded cross-attention: h [T, D] -> a [T, D] with the row's keys, values and offsets. */
static void cross_attention(
  const float * h, const float * keys, const float * values, const float * offsets,
  const float * bias, int R, int S, int D, int H, int K, float * a)
{
  const int per = K / H;
  float w[512];
  for (int r = 0; r < R; ++r) {
    const float * kr = keys + (size_t)r * K * D;
    const float * vr = values + (size_t)r * K * D;
    const float * off = offsets + (size_t)r * K;
    for (int i = 0; i < S; ++i) {
      const float * ht = h + ((size_t)r * S + i) * D;
      float * at = a + ((size_t)r * S + i) * D;
      for (int j = 0; j < K; ++j) {
        const float * kj = kr + (size_t)j * D;
        float s = off[j];
        for (int e = 0; e < D; ++e) {s += ht[e] * kj[e];}
        w[j] = s;
      }
      for (int n = 0; n < H; ++n) {softmax(w + n * per, per);}
      memcpy(at, bias, sizeof(float) * D);
      for (int j = 0; j < K; ++j) {
        const float * vj = vr + (size_t)j * D;
        for (int e = 0; e < D; ++e) {at[e] += w[j] * vj[e];}
      }
    }
  }
}

static void gelu(float * x, int n)
{
  for (int k = 0; k < n; ++k) {x[k] = 0.5f * x[k] * (1.0f + erff(x[k] * 0.70710678118654752f));}
}

/* Scratch floats xirvio_iterate needs for R rows. */
long xirvio_scratch(const int * dims, int R)
{
  const int D = dims[0], F = dims[1], S = dims[3], Z = dims[4];
  const long T = (long)R * S;
  return T * (D + D + 3 * D + D + F + (Z + 6) + 8);
}

/*
 * Run n iterations from p [R, S, 6]; write each iteration's poses to out [R, n, S, 6] and
 * leave the last in p. z [R, S, Z], scale [6], gains [n, 6]. Returns 0, or -1 for sizes the
 * kernel's fixed buffers do not take.
 */
int xirvio_iterate(
  const int * dims, const float * const * w, const float * const * c, int R, float * p,
  const float * z, const float * scale, const float * gains, int n, float * out, float * scratch)
{
  const int D = dims[0], F = dims[1], H = dims[2], S = dims[3], Z = dims[4], L = dims[5];
  const int K = dims[6];
  const int T = R * S;
  if (S > 64 || K > 512 || H <= 0 || D % H != 0 || K % H != 0 || R < 1) {return -1;}
  float * x = scratch;  /* [T, D] residual stream */
  float * h = x + (size_t)T * D;  /* [T, D] normed */
  float * qkv = h + (size_t)T * D;  /* [T, 3D] */
  float * a = qkv + (size_t)T * 3 * D;  /* [T, D] attention output */
  float * u = a + (size_t)T * D;  /* [T, F] hidden */
  float * in = u + (size_t)T * F;  /* [T, Z + 6] query input */
  float * dp = in + (size_t)T * (Z + 6);  /* [T, 8] head output */
  for (int it = 0; it < n; ++it) {
    for (int t = 0; t < T; ++t) {
      memcpy(in + (size_t)t * (Z + 6), z + (size_t)t * Z, sizeof(float) * Z);
      for (int e = 0; e < 6; ++e) {in[(size_t)t * (Z + 6) + Z + e] = p[t * 6 + e] * scale[e];}
    }
    linear(w[0], w[1], in, T, Z + 6, D, x);
    for (int t = 0; t < T; ++t) {
      const float * pos = w[2] + (size_t)(t % S) * D;
      for (int e = 0; e < D; ++e) {x[(size_t)t * D + e] += pos[e];}
    }
    for (int l = 0; l < L; ++l) {
      const float * const * lw = w + 7 + 13 * l;
      const float * const * f2 = w + 7 + 13 * L + 2 * l;
      const float * const * lc = c + 7 * l;
      layer_norm(x, lw[0], lw[1], T, D, h);
      linear(lw[2], lw[3], h, T, D, 3 * D, qkv);
      self_attention(qkv, R, S, D, H, h);
      linear(lw[4], lw[5], h, T, D, D, a);
      film_add(x, a, lc[3], lc[4], T * D);
      layer_norm(x, lw[6], lw[7], T, D, h);
      cross_attention(h, lc[0], lc[1], lc[2], lw[8], R, S, D, H, K, a);
      film_add(x, a, lc[5], lc[6], T * D);
      layer_norm(x, lw[9], lw[10], T, D, h);
      linear(lw[11], lw[12], h, T, D, F, u);
      gelu(u, T * F);
      linear(f2[0], f2[1], u, T, F, D, a);
      for (long e = 0; e < (long)T * D; ++e) {x[e] += a[e];}
    }
    layer_norm(x, w[3], w[4], T, D, h);
    linear(w[5], w[6], h, T, D, 6, dp);
    const float * g = gains + it * 6;
    for (int t = 0; t < T; ++t) {
      for (int e = 0; e < 6; ++e) {p[t * 6 + e] += dp[t * 6 + e] * g[e];}
    }
    for (int r = 0; r < R; ++r) {
      memcpy(out + (((size_t)r * n + it) * S) * 6, p + (size_t)r * S * 6, sizeof(float) * S * 6);
    }
  }
  return 0;
}
