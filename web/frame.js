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
 * @property {number|null} beta_deg      sideslip (right wind positive)
 * @property {number|null} yaw_rate_dps  body yaw rate r (nose right positive); null where not known (sfe limits)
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
 * Pitch attitudes of the alpha-theta-q safe set at the current alpha and q (seed 001); a null bound:
 * none within the computed grid.
 * @typedef {object} FramePitchLimits
 * @property {number|null} theta_min_deg
 * @property {number|null} theta_max_deg
 */

/**
 * Sideslip of the beta-r safe set at the current yaw rate (seed 001); a null bound as above.
 * @typedef {object} FrameSideslipLimits
 * @property {number|null} beta_min_deg
 * @property {number|null} beta_max_deg
 */

/**
 * Yaw rate of the beta-r safe set at the current sideslip (seed 001); a null bound as above.
 * @typedef {object} FrameYawRateLimits
 * @property {number|null} r_min_dps
 * @property {number|null} r_max_dps
 */

/**
 * @typedef {object} FrameDamage
 * @property {number} tail_loss_percent  fin span lost (seed 001: vertical-tail tip loss)
 * @property {"known"} source             given to the estimator, not detected
 */

/**
 * The limit overlays a frame carries; an instrument whose name is absent keeps its scale and
 * pointer but draws no limits. RCAM / 737 frames: speed_tape, vs_tape, bank; Citation frames:
 * speed_tape, pitch, sideslip, yaw_rate.
 * @typedef {"speed_tape"|"vs_tape"|"bank"|"pitch"|"sideslip"|"yaw_rate"} Instrument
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
 * @property {string} aircraft               "rcam" | "737" | "citation"
 * @property {Instrument[]} instruments
 * @property {FrameState} state
 * @property {FrameModes} modes
 * @property {Tape} speed_tape
 * @property {Tape} vs_tape
 * @property {FrameBank} bank
 * @property {FramePitchLimits|null} pitch_limits        null where the aircraft has no such set, or failed
 * @property {FrameSideslipLimits|null} sideslip_limits  null as pitch_limits
 * @property {FrameYawRateLimits|null} yaw_rate_limits   null as pitch_limits
 * @property {FrameDamage|null} damage                   null: no damage modelled
 * @property {Object<string, number|Object<string, number>>} coefficients  identified values and their `sigma`
 * @property {FrameScenario} scenario
 */

// Dotted paths into the message; a path ending at an object or a list copies it whole (the limit
// objects so, because they may be null as a whole). `schema`
// is drawn by nothing: it keeps the contract version on the frame that window.__pfd.lastFrame shows.
export const FRAME_FIELDS = Object.freeze([
  "schema",
  "t_s",
  "status",
  "status_reasons",
  "source",
  "envelope_source",
  "envelope_age_s",
  "aircraft",
  "instruments",
  "state.ias_kt",
  "state.altitude_ft",
  "state.vs_fpm",
  "state.phi_deg",
  "state.theta_deg",
  "state.beta_deg",
  "state.yaw_rate_dps",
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
  "pitch_limits",
  "sideslip_limits",
  "yaw_rate_limits",
  "damage",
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

/**
 * Whether the frame carries the limits of one instrument (see Instrument).
 * @param {Frame} frame
 * @param {Instrument} name
 */
export function hasInstrument(frame, name) {
  return frame.instruments.includes(name);
}

/** Attitude is drawn only when both angles are known. */
export function hasAttitude(frame) {
  return frame.state.phi_deg !== null && frame.state.theta_deg !== null;
}
