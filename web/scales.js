// Value -> SVG-coordinate mappings of the PFD tapes, the bank scale, the pitch ladder, the slip/skid
// index and the yaw-rate scale.
//
// Pure functions of their arguments and of the fixed geometry below, so that the browser tests
// can call them (page.evaluate("PFDScales.vsToY(2000)")) and compare rendered positions with the
// `limits` frame. All coordinates are SVG user units of the 760 x 532 PFD viewBox (the heading tape and the baro setting end at 524).
//
// Written as a plain script without import/export, so that it runs both standalone as a classic
// <script> (the tests load it into an empty page) and as the instruments' side-effect import
// (`import "../scales.js"`; an ES module evaluates once per page, so they share one PFDScales).
"use strict";

const PFDScales = (() => {
  // Speed tape (left of the attitude indicator): IAS in kt, +-40 kt visible about the readout,
  // ticks every 10 kt, labels every 20 kt (A32NX VerticalTape layout, pfd_ecosystem.md 1.1).
  const SPEED = Object.freeze({
    x: 96, width: 92, yCenter: 280, halfHeight: 180, halfRangeKt: 40, pxPerKt: 180 / 40,
    tickKt: 10, labelKt: 20,
  });

  // Altitude tape (right of the attitude indicator): +-400 ft visible, ticks 100 ft, labels 200 ft.
  const ALT = Object.freeze({
    x: 572, width: 92, yCenter: 280, halfHeight: 180, halfRangeFt: 400,
    tickFt: 100, labelFt: 200,
  });

  // Vertical-speed tape: +-6000 fpm on a piecewise-linear scale with breaks at 1000 and 2000 fpm
  // (A32NX VerticalSpeedIndicator: 0-1000 takes 57 % of the half scale, 1000-2000 and 2000-6000
  // 21 % each). The pointer and the bands are clamped at +-6000 fpm.
  const VS = Object.freeze({
    x: 684, width: 52, yCenter: 280,
    breaksFpm: [0, 1000, 2000, 6000],
    breaksPx: [0, 97, 133, 170],
  });

  // Bank scale: a fixed arc above the attitude centre; 0 deg at the top, marks at 10/20/30/45/60.
  const BANK = Object.freeze({
    cx: 380, cy: 280, radius: 165, scaleEndDeg: 60, ticksDeg: [10, 20, 30, 45, 60],
  });

  // Pitch ladder (attitude.js): 6 px per deg of pitch about the attitude centre; the ladder turns
  // with -phi and moves with theta. Rungs within ladderHalfPx of the aircraft symbol are drawn
  // (+-20.8 deg: inside the bank arc at any bank); the pitch-limit symbols keep to the same window.
  const PITCH = Object.freeze({ cx: BANK.cx, cy: BANK.cy, pxPerDeg: 6, ladderHalfPx: 125 });

  // Slip/skid index: a trapezoid right under the bank pointer (Airbus/Boeing PFD), turning with it
  // about the attitude centre, centred radius px above the centre. It moves along the pointer's
  // base as the ball would: beta > 0 (relative wind from the right) moves it right, so that right
  // rudder centres it. One trapezoid width (widthPx, its wide lower edge) per 6 deg of sideslip,
  // clipped at +-rangeDeg; the sideslip limits are marked on the same scale. +-15 deg: the Citation's
  // limits at its shipped condition come in from +-20.5 deg (undamaged, beyond the scale: unmarked) to
  // +-13 deg at 50 % tail loss and +-7.4 deg at 75 % (core/citation/online.py).
  const SLIP = Object.freeze({ radius: 143, widthPx: 24, heightPx: 7, pxPerDeg: 4, rangeDeg: 15 });

  // Yaw-rate scale: a fixed horizontal scale in the black band between the mode row (ends at 50)
  // and the attitude display (starts at 84), above the bank scale: +-25 deg/s over +-90 px (3.6 px
  // per deg/s), ticks every 5 deg/s, long ticks every 10 deg/s; the pointer under the scale line is
  // clipped at the ends. r > 0 (nose right) is right of centre. +-25 deg/s: the Citation's yaw-rate
  // limits are +-43 deg/s undamaged (unmarked), +-21 at 50 % tail loss, +-11 at 75 %.
  const YAW = Object.freeze({ xCenter: 380, y: 70, pxPerDps: 3.6, rangeDps: 25, tickDps: 5, majorDps: 10 });

  // Heading tape (below the attitude indicator, A32NX layout): 6 px per deg, about +-29 deg visible,
  // ticks every 5 deg, labels every 10 deg written in tens of degrees (9 = 090).
  const HDG = Object.freeze({
    x: 206, width: 348, y: 482, height: 40, xCenter: 380, pxPerDeg: 6, tickDeg: 5, labelDeg: 10,
  });

  // Screen x of heading h (deg) with the tape centred on heading c, taking the shorter way round
  // the compass so that 355 sits left of 005.
  function headingToX(hDeg, centreDeg) {
    const d = ((hDeg - centreDeg) % 360 + 540) % 360 - 180;
    return HDG.xCenter + d * HDG.pxPerDeg;
  }

  function speedToY(iasKt, centreIasKt) {
    return SPEED.yCenter - (iasKt - centreIasKt) * SPEED.pxPerKt;
  }

  // Visible speed window [lo, hi] in kt for the current IAS.
  function speedWindow(centreIasKt) {
    return [centreIasKt - SPEED.halfRangeKt, centreIasKt + SPEED.halfRangeKt];
  }

  function altToY(altFt, centreAltFt) {
    return ALT.yCenter - (altFt - centreAltFt) * (ALT.halfHeight / ALT.halfRangeFt);
  }

  // Distance above the tape centre (px) of a vertical speed, clamped at the scale ends.
  function vsOffsetPx(vsFpm) {
    const a = Math.min(Math.abs(vsFpm), VS.breaksFpm[VS.breaksFpm.length - 1]);
    let i = 1;
    while (a > VS.breaksFpm[i]) i += 1;
    const f0 = VS.breaksFpm[i - 1], f1 = VS.breaksFpm[i];
    const p0 = VS.breaksPx[i - 1], p1 = VS.breaksPx[i];
    const off = p0 + (a - f0) / (f1 - f0) * (p1 - p0);
    return vsFpm < 0 ? -off : off;
  }

  function vsToY(vsFpm) {
    return VS.yCenter - vsOffsetPx(vsFpm);
  }

  // Point on the bank arc at bank angle phi (deg). The pointer is a sky pointer that turns with
  // the horizon, so a right bank (phi > 0) sits left of the top mark.
  function bankToPoint(phiDeg, radius = BANK.radius) {
    const a = phiDeg * Math.PI / 180;
    return { x: BANK.cx - radius * Math.sin(a), y: BANK.cy - radius * Math.cos(a) };
  }

  // Where the ladder draws pitch p (deg), dx px right of its centreline, with the aircraft at
  // pitch theta and bank phi: the ladder's own transform, rotate(-phi about the centre) after
  // translate(0, theta px).
  function pitchToPoint(pDeg, thetaDeg, phiDeg, dx = 0) {
    return rotateAboutCentre(PITCH.cx + dx, PITCH.cy - (pDeg - thetaDeg) * PITCH.pxPerDeg, phiDeg);
  }

  // (x, y) turned as the horizon turns at bank phi: by -phi (deg) about the attitude centre.
  function rotateAboutCentre(x, y, phiDeg) {
    const a = -phiDeg * Math.PI / 180, c = Math.cos(a), s = Math.sin(a);
    const dx = x - PITCH.cx, dy = y - PITCH.cy;
    return { x: PITCH.cx + c * dx - s * dy, y: PITCH.cy + s * dx + c * dy };
  }

  // Offset (px, right positive, along the bank pointer's base) of the slip index at sideslip beta.
  function slipOffsetPx(betaDeg) {
    return Math.max(-SLIP.rangeDeg, Math.min(SLIP.rangeDeg, betaDeg)) * SLIP.pxPerDeg;
  }

  // Centre of the slip index at sideslip beta and bank phi.
  function slipToPoint(betaDeg, phiDeg) {
    return rotateAboutCentre(BANK.cx + slipOffsetPx(betaDeg), BANK.cy - SLIP.radius, phiDeg);
  }

  function yawRateToX(rDps) {
    return YAW.xCenter + Math.max(-YAW.rangeDps, Math.min(YAW.rangeDps, rDps)) * YAW.pxPerDps;
  }

  // Clamp a band [lo, hi] to the window [wLo, wHi]; null when nothing of it is visible.
  // A null end of a band means the band is unbounded on that side.
  function clampBand(band, wLo, wHi) {
    const lo = band[0] === null ? -Infinity : band[0];
    const hi = band[1] === null ? Infinity : band[1];
    if (hi <= wLo || lo >= wHi || hi <= lo) return null;
    return [Math.max(lo, wLo), Math.min(hi, wHi)];
  }

  return Object.freeze({
    SPEED, ALT, VS, BANK, HDG, PITCH, SLIP, YAW,
    speedToY, speedWindow, altToY, vsOffsetPx, vsToY, bankToPoint, headingToX, clampBand,
    pitchToPoint, rotateAboutCentre, slipOffsetPx, slipToPoint, yawRateToX,
  });
})();

window.PFDScales = PFDScales;
