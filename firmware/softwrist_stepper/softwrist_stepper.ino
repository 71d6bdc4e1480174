// softwrist_stepper.ino - firmware of the softwrist tendon-driven wrist, protocol version 2.
//
// Board: Arduino Uno / Nano (ATmega328P) or Mega 2560, 16 MHz, with four STEP/DIR stepper drivers
// (A4988, DRV8825, TMC2208/2209 in STEP/DIR mode), pinout of the common "CNC Shield V3"
// (see firmware/README.md). No libraries: trapezoidal stepping is implemented by hand.
//
// Protocol: docs/protocol.md, byte for byte the same as src/softwrist/hardware/codec.py.
//   frame   = '$' payload '*' CK '\n'   (optional '\r' before '\n', at most 96 bytes)
//   CK      = CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of the payload, 4 upper-case hex digits
//   host -> device: H,seq  T,seq,p1,p2,p3,p4  E,seq  D,seq  X,seq  P,seq
//   device -> host: B,ver,id  V,seq,ver,id  S,seq,p1,p2,p3,p4,flags,rx_errors  N,seq,code
//
// Motion: a 10 kHz Timer1 interrupt generates the step pulses of all four motors with 16-bit
// phase accumulators; every 1 ms (and at once when a target changes) the main loop updates each
// motor's speed towards its target, |dv| <= A dt, with a braking rule for speeds held for a
// period T: u = sqrt((A T)^2 + 2 A d) - A T is the largest speed from which the motor still stops
// within the d steps left (u T + u^2 / (2 A) <= d). On that final approach the interrupt never
// steps past the target, so a move ends on its target without overshoot however late the next
// update comes. The emulator integrates the same limits exactly (softwrist.model.actuation).

#include <Arduino.h>
#include <avr/wdt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

// ---- configuration (keep consistent with softwrist.model.actuation.StepperConfig) ----------
#define PROTOCOL_VERSION 2
static const char FIRMWARE_ID[] = "softwrist-fw-0.2.0";  // [A-Za-z0-9._-]{1,24}
static const unsigned long BAUD = 115200;
static const unsigned long WATCHDOG_MS = 500;  // disable when no valid frame for this long
static const float MAX_SPEED = 4000.0f;        // microsteps/s, <= ISR_HZ / 2
static const float MAX_ACCEL = 20000.0f;       // microsteps/s^2
static const long MIN_POS = -6400;             // microsteps (inclusive)
static const long MAX_POS = 6400;
static const unsigned long ISR_HZ = 10000;     // step-generation rate
static const unsigned long CONTROL_US = 1000;  // velocity-profile update period
#define USE_AVR_WDT 1                          // hardware watchdog resets a hung sketch

// CNC Shield V3: X, Y, Z, A (A cloned to D12/D13 with the shield's jumpers)
static const uint8_t STEP_PIN[4] = {2, 3, 4, 12};
static const uint8_t DIR_PIN[4] = {5, 6, 7, 13};
static const uint8_t ENABLE_PIN = 8;  // shared, active low

// ---- protocol constants ---------------------------------------------------------------------
#define MAX_FRAME 96  // '$' .. '\n' inclusive
#define MAX_BODY (MAX_FRAME - 2)
#define MAX_FIELDS 8
enum { F_ENABLED = 1, F_MOVING = 2, F_WATCHDOG = 4, F_ESTOP = 8, F_STALLED = 16 };
enum { NACK_UNSUPPORTED = 1 /* reserved, never sent by this firmware */, NACK_OUT_OF_RANGE = 2 };

// ---- state ----------------------------------------------------------------------------------
volatile long position[4];   // microsteps, written by the ISR
volatile uint16_t rate[4];   // steps per ISR tick * 65536 (< 32768: a pulse needs two ticks)
volatile int8_t stepDir[4];  // +1 or -1
volatile long stopAt[4];     // on the final approach the ISR does not step past this position
volatile uint8_t approach;   // bit i: motor i is on its final approach to stopAt[i]
volatile uint8_t driversOn;  // the ISR pulses only while the drivers are energised
static float velocity[4];    // microsteps/s
static long target[4];       // microsteps
static uint8_t flags = 0;
static uint16_t rxErrors = 0;
static unsigned long lastValidMs = 0;
static unsigned long lastControlUs = 0;
static bool targetChanged = false;

static char body[MAX_BODY + 1];
static uint8_t bodyLen = 0;
static uint8_t rxState = 0;  // 0 idle, 1 in frame, 2 skipping an overlong line

// ---- step generation --------------------------------------------------------------------------
ISR(TIMER1_COMPA_vect) {
  static uint16_t phase[4];
  static uint8_t high = 0;
  for (uint8_t i = 0; i < 4; i++) {
    if (high & (1 << i)) digitalWrite(STEP_PIN[i], LOW);
  }
  high = 0;
  if (!driversOn) return;
  for (uint8_t i = 0; i < 4; i++) {
    uint16_t before = phase[i];
    phase[i] += rate[i];
    if (phase[i] < before) {  // accumulator wrapped: one step
      if ((approach & (1 << i)) && position[i] == stopAt[i]) continue;  // arrived
      digitalWrite(STEP_PIN[i], HIGH);
      high |= (1 << i);
      position[i] += stepDir[i];
    }
  }
}

static long readPosition(uint8_t i) {
  noInterrupts();
  long p = position[i];
  interrupts();
  return p;
}

// Sets the speed of motor i (microsteps/s); on the final approach the ISR stops at target[i].
static void setVelocity(uint8_t i, float v, bool finalApproach) {
  velocity[i] = v;
  float steps_per_tick = fabs(v) / (float)ISR_HZ;
  uint16_t r = (uint16_t)(steps_per_tick * 65536.0f);
  if (r > 32767) r = 32767;
  int8_t d = (v < 0) ? -1 : 1;
  noInterrupts();
  if (d != stepDir[i]) {
    stepDir[i] = d;
    digitalWrite(DIR_PIN[i], d > 0 ? HIGH : LOW);
  }
  rate[i] = r;
  stopAt[i] = target[i];
  if (finalApproach) approach |= (uint8_t)(1 << i);
  else approach &= (uint8_t)~(1 << i);
  interrupts();
}

// The speed of motor i for the next period: |dv| <= a = A dt, and the braking rule of the header.
static void updateMotor(uint8_t i, float a) {
  const float aT = MAX_ACCEL * (CONTROL_US * 1e-6f);  // speed change in one nominal period
  long err = target[i] - readPosition(i);
  float v = velocity[i];
  if (!(flags & F_ENABLED)) {
    setVelocity(i, 0.0f, false);
  } else if (err == 0) {  // at the target: hold it, or brake through it if passing at speed
    bool arrived = (approach & (1 << i)) || fabs(v) <= a;
    setVelocity(i, arrived ? 0.0f : v - (v > 0 ? a : -a), arrived);
  } else {
    float s = err > 0 ? 1.0f : -1.0f;
    float w = s * v;  // speed towards the target, microsteps/s
    float u = sqrtf(aT * aT + 2.0f * MAX_ACCEL * fabs((float)err)) - aT;
    if (w >= 0.0f && w <= u + a) {  // can stop on the target: final approach
      float next = w + a;
      if (next > MAX_SPEED) next = MAX_SPEED;
      if (next > u) next = u;
      setVelocity(i, s * next, true);
    } else if (w > 0.0f) {  // too fast to stop in time: brake, pass the target, come back
      setVelocity(i, s * (w - a), false);
    } else {  // moving away from the target: turn round
      float next = w + a;
      setVelocity(i, s * (next > u ? u : next), false);
    }
  }
}

static void updateProfile(float dt) {
  float a = MAX_ACCEL * dt;
  for (uint8_t i = 0; i < 4; i++) updateMotor(i, a);
}

static bool moving() {
  for (uint8_t i = 0; i < 4; i++) {
    if (velocity[i] != 0.0f || readPosition(i) != target[i]) return true;
  }
  return false;
}

// Disable at once: the step interrupt stops with every rate zeroed in one atomic section before
// the drivers are de-energised (no pulse reaches a disabled driver); targets follow the positions.
static void halt(uint8_t setFlag) {
  noInterrupts();
  driversOn = 0;
  for (uint8_t i = 0; i < 4; i++) rate[i] = 0;
  digitalWrite(ENABLE_PIN, HIGH);
  interrupts();
  flags = (flags & ~F_ENABLED) | setFlag;
  for (uint8_t i = 0; i < 4; i++) {
    target[i] = readPosition(i);
    setVelocity(i, 0.0f, false);
  }
}

static void enableMotors() {
  flags = F_ENABLED;  // clears WATCHDOG and ESTOP
  for (uint8_t i = 0; i < 4; i++) {
    target[i] = readPosition(i);
    setVelocity(i, 0.0f, true);
  }
  digitalWrite(ENABLE_PIN, LOW);
  noInterrupts();
  driversOn = 1;
  interrupts();
}

// ---- framing ----------------------------------------------------------------------------------
// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final XOR ("123456789": 29B1).
static uint16_t crc16(const char *data, uint8_t len) {
  uint16_t crc = 0xFFFF;
  for (uint8_t k = 0; k < len; k++) {
    crc ^= (uint16_t)((uint8_t)data[k]) << 8;
    for (uint8_t b = 0; b < 8; b++) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  }
  return crc;
}

static const char HEX_DIGITS[] = "0123456789ABCDEF";

static void sendPayload(const char *payload) {
  uint8_t len = (uint8_t)strlen(payload);
  uint16_t crc = crc16(payload, len);
  Serial.write('$');
  Serial.write((const uint8_t *)payload, len);
  Serial.write('*');
  for (int8_t shift = 12; shift >= 0; shift -= 4) Serial.write(HEX_DIGITS[(crc >> shift) & 0x0F]);
  Serial.write('\n');
}

static char *appendLong(char *out, long value) {
  *out++ = ',';
  ltoa(value, out, 10);
  return out + strlen(out);
}

static void sendStatus(long seq) {
  char out[MAX_BODY];
  char *end = out;
  *end++ = 'S';
  end = appendLong(end, seq);
  for (uint8_t i = 0; i < 4; i++) end = appendLong(end, readPosition(i));
  end = appendLong(end, flags | (moving() ? F_MOVING : 0));
  end = appendLong(end, rxErrors);
  sendPayload(out);
}

static void sendNack(long seq, uint8_t code) {
  char out[24];
  char *end = out;
  *end++ = 'N';
  end = appendLong(end, seq);
  appendLong(end, code);
  sendPayload(out);
}

static void sendIdentity(char tag, long seq) {  // 'B' banner (no seq) or 'V' HELLO reply
  char out[48];
  char *end = out;
  *end++ = tag;
  if (tag == 'V') end = appendLong(end, seq);
  end = appendLong(end, PROTOCOL_VERSION);
  *end++ = ',';
  strcpy(end, FIRMWARE_ID);
  sendPayload(out);
}

// Strict decimal integer: optional '-', 1..10 digits, within [lo, hi].
static bool parseLong(const char *s, long lo, long hi, long *out) {
  bool neg = (*s == '-');
  if (neg) s++;
  uint8_t digits = 0;
  long long v = 0;
  while (*s) {
    if (*s < '0' || *s > '9' || ++digits > 10) return false;
    v = v * 10 + (*s++ - '0');
  }
  if (digits == 0) return false;
  if (neg) v = -v;
  if (v < lo || v > hi) return false;
  *out = (long)v;
  return true;
}

static int8_t hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;  // lower case is invalid, as in codec.py
}

// Checks the checksum and splits the payload in place; returns the number of fields or -1.
static int8_t splitFrame(char *text, uint8_t len, char *fields[]) {
  if (len > 0 && text[len - 1] == '\r') len--;
  if (len < 6 || text[len - 5] != '*') return -1;
  uint8_t payloadLen = len - 5;
  for (uint8_t k = 0; k < payloadLen; k++) {
    if (text[k] < 0x20 || text[k] > 0x7E) return -1;
  }
  uint16_t check = 0;
  for (uint8_t k = payloadLen + 1; k < len; k++) {
    int8_t digit = hexValue(text[k]);
    if (digit < 0) return -1;
    check = (uint16_t)((check << 4) | (uint8_t)digit);
  }
  if (crc16(text, payloadLen) != check) return -1;
  text[payloadLen] = '\0';
  int8_t n = 0;
  fields[n++] = text;
  for (char *c = text; *c; c++) {
    if (*c == ',') {
      if (n == MAX_FIELDS) return -1;
      *c = '\0';
      fields[n++] = c + 1;
    }
  }
  return n;
}

// Handles one frame body; returns false if the frame is rejected (counted as an rx error).
// Frames of the device -> host types (S, N, V, B: an echo, or a second board on the line) are
// rejected like unknown types: counted, not answered, and they do not feed the watchdog.
static bool handleFrame(char *text, uint8_t len) {
  char *f[MAX_FIELDS];
  int8_t n = splitFrame(text, len, f);
  if (n < 1 || strlen(f[0]) != 1) return false;
  char tag = f[0][0];
  long seq = 0;
  if (!strchr("HTEDXP", tag) || n != (tag == 'T' ? 6 : 2)) return false;
  if (!parseLong(f[1], 0, 65535, &seq)) return false;
  long p[4];
  if (tag == 'T') {
    for (uint8_t i = 0; i < 4; i++) {
      if (!parseLong(f[2 + i], -2147483647L - 1, 2147483647L, &p[i])) return false;
    }
  }
  lastValidMs = millis();  // any valid frame feeds the watchdog
  switch (tag) {
    case 'H': sendIdentity('V', seq); return true;
    case 'T':
      for (uint8_t i = 0; i < 4; i++) {
        if (p[i] < MIN_POS || p[i] > MAX_POS) { sendNack(seq, NACK_OUT_OF_RANGE); return true; }
      }
      if (flags & F_ENABLED) {
        for (uint8_t i = 0; i < 4; i++) {
          if (target[i] != p[i]) targetChanged = true;
          target[i] = p[i];
        }
      }
      break;
    case 'E': enableMotors(); break;
    case 'D': halt(0); break;
    case 'X': halt(F_ESTOP); break;
    default: break;  // 'P'
  }
  sendStatus(seq);
  return true;
}

// The decoder state machine of codec.Decoder.
static void feedByte(char c) {
  if (c == '$') {
    if (rxState == 1) rxErrors++;  // abandoned partial frame
    rxState = 1;
    bodyLen = 0;
  } else if (rxState == 1) {
    if (c == '\n') {
      rxState = 0;
      body[bodyLen] = '\0';
      if (!handleFrame(body, bodyLen)) rxErrors++;
    } else if (bodyLen >= MAX_BODY) {
      rxErrors++;  // overlong: skip the rest of the line
      rxState = 2;
    } else {
      body[bodyLen++] = c;
    }
  } else if (rxState == 2) {
    if (c == '\n') rxState = 0;
  } else if (c != '\r' && c != '\n') {
    rxErrors++;  // stray byte
  }
}

// ---- setup and loop -------------------------------------------------------------------------
static void startStepTimer() {
  noInterrupts();
  TCCR1A = 0;
  TCCR1B = (1 << WGM12) | (1 << CS11);  // CTC, prescaler 8: 2 MHz
  OCR1A = (uint16_t)(F_CPU / 8 / ISR_HZ - 1);
  TCNT1 = 0;
  TIMSK1 |= (1 << OCIE1A);
  interrupts();
}

void setup() {
#if USE_AVR_WDT
  MCUSR = 0;  // a set WDRF keeps the watchdog on: without this a reset loops on boards that
  wdt_disable();  // lack a bootloader clearing it (Optiboot does; old Mega 2560 loaders do not)
#endif
  digitalWrite(ENABLE_PIN, HIGH);  // drivers off until ENABLE: the level is set before the pin
  pinMode(ENABLE_PIN, OUTPUT);     // becomes an output, so it never drives the drivers on at boot
  for (uint8_t i = 0; i < 4; i++) {
    pinMode(STEP_PIN[i], OUTPUT);
    pinMode(DIR_PIN[i], OUTPUT);
    digitalWrite(DIR_PIN[i], HIGH);
    stepDir[i] = 1;
    position[i] = 0;
    target[i] = 0;
    velocity[i] = 0.0f;
  }
  Serial.begin(BAUD);
  startStepTimer();
  lastValidMs = millis();
  lastControlUs = micros();
  sendIdentity('B', 0);  // boot banner
#if USE_AVR_WDT
  wdt_enable(WDTO_250MS);
#endif
}

void loop() {
#if USE_AVR_WDT
  wdt_reset();
#endif
  while (Serial.available() > 0) feedByte((char)Serial.read());
  if ((flags & F_ENABLED) && millis() - lastValidMs > WATCHDOG_MS) halt(F_WATCHDOG);
  unsigned long now = micros();
  if (targetChanged || now - lastControlUs >= CONTROL_US) {
    float dt = (now - lastControlUs) * 1e-6f;
    lastControlUs = now;
    targetChanged = false;
    updateProfile(dt);
  }
}
