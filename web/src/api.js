// Thin client of the kinemo REST API (docs/API.md). Every error response of the server is
// {"error": {"status", "code", "message"}}; it is thrown as an Error with that message.

export class ApiError extends Error {
  constructor(status, code, message) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

export async function api(method, path, body, contentType = 'application/json') {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
    init.headers['Content-Type'] = contentType;
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (e) {
    throw new ApiError(0, 'network', `cannot reach the kinemo server (${e.message})`);
  }
  const text = await response.text();
  let json = null;
  try {
    json = text ? JSON.parse(text) : null;
  } catch {
    throw new ApiError(response.status, 'bad_response', `${method} ${path}: not JSON: ${text.slice(0, 80)}`);
  }
  if (!response.ok) {
    const error = json && json.error ? json.error : { code: 'http', message: `HTTP ${response.status}` };
    throw new ApiError(response.status, error.code, error.message);
  }
  return json;
}
