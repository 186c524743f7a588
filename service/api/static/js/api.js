// Calls to the ccfg API (same origin). Every error answer is an RFC 9457 problem document; it is thrown as an
// ApiError with its title and detail, which the views show as they are.

const KEY_STORE = 'ccfg.adminKey';

export class ApiError extends Error {
  constructor(status, title, detail, type = 'about:blank', body = null) {
    super(`${title}: ${detail}`);
    this.status = status;
    this.title = title;
    this.detail = detail;
    this.type = type;
    this.body = body;
  }
}

async function problemOf(response) {
  const type = response.headers.get('content-type') || '';
  if (type.includes('json')) {
    try {
      const body = await response.json();
      const detail = typeof body.detail === 'string' ? body.detail : JSON.stringify(body.detail ?? body);
      return new ApiError(response.status, body.title || response.statusText || `HTTP ${response.status}`,
        detail, body.type, body);
    } catch {
      // not JSON after all: fall through
    }
  }
  return new ApiError(response.status, response.statusText || `HTTP ${response.status}`,
    `the server answered ${response.status} without a problem document`);
}

/** fetch() that throws ApiError for error answers and for network failures. */
export async function request(path, options = {}) {
  let response;
  try {
    response = await fetch(path, options);
  } catch (err) {
    throw new ApiError(0, 'Network error', `${path}: ${err.message}`);
  }
  if (!response.ok) throw await problemOf(response);
  return response;
}

export async function getJSON(path) {
  return (await request(path, { headers: { Accept: 'application/json' } })).json();
}

export async function postJSON(path, body, headers = {}) {
  const response = await request(path, {
    method: 'POST', headers: { 'Content-Type': 'application/json', Accept: 'application/json', ...headers },
    body: JSON.stringify(body),
  });
  return response.json();
}

export async function postForm(path, form, headers = {}) {
  const response = await request(path, { method: 'POST', headers: { Accept: 'application/json', ...headers },
    body: form });
  return response.json();
}

/** A binary answer (a PNG, a GLB) as an object URL (the caller revokes it). */
export async function getBlobURL(path) {
  const response = await request(path);
  return URL.createObjectURL(await response.blob());
}

// ---------------------------------------------------------------------------------------- admin key

/** The admin API key typed in: kept in this tab's sessionStorage only (gone when the tab closes). */
export const adminKey = {
  get: () => sessionStorage.getItem(KEY_STORE) || '',
  set: (key) => sessionStorage.setItem(KEY_STORE, key),
  clear: () => sessionStorage.removeItem(KEY_STORE),
};

export function adminHeaders() {
  const key = adminKey.get();
  if (!key) throw new ApiError(401, 'Unauthorized', 'type the admin API key first (Admin: API key)');
  return { 'X-API-Key': key };
}

// ---------------------------------------------------------------------------------------- touch-code colours

const colourCache = new Map();

/** The renderer's colour, text form and hand parts of each code ({code: record}), from /ui/touch-code-colours. */
export async function codeColours(codes) {
  const missing = [...new Set(codes.map(Number))].filter((c) => !colourCache.has(c));
  for (let i = 0; i < missing.length; i += 200) {
    const query = missing.slice(i, i + 200).map((c) => `code=${c}`).join('&');
    for (const rec of await getJSON(`/ui/touch-code-colours?${query}`)) colourCache.set(rec.code, rec);
  }
  return Object.fromEntries(codes.map((c) => [Number(c), colourCache.get(Number(c))]));
}

/** Object keys are "<category>/<name>": the category of a key. */
export const categoryOfKey = (key) => String(key).split('/')[0];
