// The one reader of the raw `limits` message of WS /ws/pfd (docs/INTERFACES.md, "The `limits`
// object"). The instruments and the side panel get the typed Frame below: the same layout as the
// message, holding exactly the fields in FRAME_FIELDS, so that the fields the display depends on
// are listed in one place and checked against the server's frames (tests/web/test_frame_fields.py).

/**
 * A band to avoid on a tape's own scale (IAS kt or ft/min); a null end is unbounded on that side.
 * @typedef {[number|null, number|null]} Band
 */

/**
 * @typedef {object} Tape
 * @property {Band[]} amber  no equilibrium at the current flight-path angle (seed 000 Sec. 3)
 * @property {Band[]} red    outside the manoeuvring envelope (seed 000 Sec. 3)
 */

/**
 * Aircraft state as measured; phi and theta are null while attitude is unavailable (sensor dropout).
 * @typedef {object} FrameState
 * @property {number} ias_kt
 * @property {number} altitude_ft
 * @property {number} vs_fpm
 * @property {number|null} phi_deg
 * @property {number|null} theta_deg
 * @property {number|null} heading_deg   true heading in [0, 360); null where none is known (sfe limits)
 * @property {number|null} mach
 * @property {boolean} ground_contact     the flight has ended on the terrain
 */

/**
 * The autopilot's modes (flight-mode annunciator); every field null where no autopilot flies.
 * @typedef {object} FrameModes
 * @property {"SPD"|"SPD PROT"|null} speed
 * @property {"ALT"|"FPA"|null} vertical
 * @property {"ROLL"|null} lateral
 * @property {number|null} selected_altitude_ft  null in FPA
 */

/**
 * @typedef {object} FrameBank
 * @property {number} amber_deg         the static bank caution (35 deg, seed 000 Sec. 3)
 * @property {number|null} phi_max_deg  bank beyond which the turn stalls (seed 000 eq. 29); null: none known
 */

/**
 * @typedef {object} FrameScenario
 * @property {string} name
 * @property {Array<object>} events_applied  the newest events applied (at most 8), as the scenario schema writes them
 */

/**
 * @typedef {object} Frame
 * @property {string} schema                 "sfe/limits/v1"
 * @property {number} t_s                    simulation time
 * @property {"ok"|"degraded"|"failed"} status
 * @property {string[]} status_reasons
 * @property {string} source                 "identified" | "oracle" | "database"
 * @property {string|null} envelope_source
 * @property {number|null} envelope_age_s
 * @property {FrameState} state
 * @property {FrameModes} modes
 * @property {Tape} speed_tape
 * @property {Tape} vs_tape
 * @property {FrameBank} bank
 * @property {Object<string, number|Object<string, number>>} coefficients  identified values and their `sigma`
 * @property {FrameScenario} scenario
 */

// Dotted paths into the message; a path ending at an object or a list copies it whole. `schema`
// is drawn by nothing: it keeps the contract version on the frame that window.__pfd.lastFrame shows.
export const FRAME_FIELDS = Object.freeze([
  "schema",
  "t_s",
  "status",
  "status_reasons",
  "source",
  "envelope_source",
  "envelope_age_s",
  "state.ias_kt",
  "state.altitude_ft",
  "state.vs_fpm",
  "state.phi_deg",
  "state.theta_deg",
  "state.heading_deg",
  "state.mach",
  "state.ground_contact",
  "modes.speed",
  "modes.vertical",
  "modes.lateral",
  "modes.selected_altitude_ft",
  "speed_tape.amber",
  "speed_tape.red",
  "vs_tape.amber",
  "vs_tape.red",
  "bank.amber_deg",
  "bank.phi_max_deg",
  "coefficients",
  "scenario.name",
  "scenario.events_applied",
]);

const PATHS = FRAME_FIELDS.map((p) => p.split("."));

/**
 * The typed frame of a decoded `limits` message (or of a Frame, which reads back unchanged).
 * @param {object} message
 * @returns {Frame}
 */
export function readFrame(message) {
  const frame = {};
  for (const path of PATHS) {
    let src = message, dst = frame;
    const last = path.length - 1;
    for (let i = 0; i < last; i++) {
      src = src[path[i]];
      dst = dst[path[i]] || (dst[path[i]] = {});
    }
    dst[path[last]] = src[path[last]];
  }
  return frame;
}

/**
 * @param {string} text  one WebSocket message
 * @returns {Frame}
 */
export function parseFrame(text) {
  return readFrame(JSON.parse(text));
}

/** Attitude is drawn only when both angles are known. */
export function hasAttitude(frame) {
  return frame.state.phi_deg !== null && frame.state.theta_deg !== null;
}
