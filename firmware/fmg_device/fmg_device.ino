// fmg_device.ino - the FMG harness's firmware: 32 FlexiForce A301 FSRs at 100 Hz over serial.
//
// Board: Arduino Uno (ATmega328P, 16 MHz, 10-bit ADC).
// Sensors: 32 FSRs, each in a voltage divider with a 150 kOhm resistor to ground, read
// through two CD74HC4067 16-channel analog multiplexers that share their select lines.
// Protocol: version 1 of docs/protocol.md (77-byte frames, CRC-16/CCITT-FALSE, 115200 8N1).
//
// Wiring (both muxes powered from 5 V, EN tied to GND):
//   S0..S3 of both muxes  -> D4, D5, D6, D7   (PORTD bits 4..7: one write selects a channel)
//   mux A SIG (channels 0..15)  -> A0
//   mux B SIG (channels 16..31) -> A1
//   FSR i: 5 V -> FSR -> mux input (i % 16) of mux A (i < 16) or B; 150 kOhm from that
//   input to GND. Channel i is sensor i + 1 of the layout: 0-17 harness back, 18-27
//   shoulder strap, 28-31 upper-arm band (twin/fmg/layout.py).
//
// Timing: a scan is started every 10 000 us on the micros() clock, scheduled as
// start_k = start_0 + k * 10 000 (no drift accumulation). A scan takes about 3.5 ms
// (32 channels x (dummy + real conversion) at ADC clock 250 kHz); sending 77 bytes takes
// 6.7 ms on the wire, mostly after loop() has returned (interrupt-driven TX buffer). If a
// scan starts late by more than a period the missed slots are skipped, not invented:
// seq counts scans actually taken, t_us says when.
//
// This file cannot be flashed from the twin's CI; see firmware/README.md.

#include <Arduino.h>

static const uint8_t N_CHANNELS = 32;
static const uint8_t PAYLOAD_LEN = 72;  // seq (4) + t_us (4) + 32 x uint16 counts (64)
static const uint8_t FRAME_LEN = 77;    // sync (2) + length (1) + payload + crc (2)
static const uint32_t PERIOD_US = 10000UL;  // 100 Hz
static const uint8_t SETTLE_US = 10;     // mux + divider settling before the dummy read

static uint8_t frame[FRAME_LEN];
static uint32_t seq = 0;
static uint32_t next_scan_us;

// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor.
// Check value: crc16("123456789") == 0x29B1.
static uint16_t crc16(const uint8_t *data, uint8_t len) {
  uint16_t crc = 0xFFFF;
  while (len--) {
    crc ^= (uint16_t)(*data++) << 8;
    for (uint8_t b = 0; b < 8; b++) {
      crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
  }
  return crc;
}

static void put_u16(uint8_t *p, uint16_t v) {  // little-endian, as all fields
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v) {
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
  p[2] = (uint8_t)(v >> 16);
  p[3] = (uint8_t)(v >> 24);
}

static void select_channel(uint8_t ch) {
  // S0..S3 are PD4..PD7: keep PD0/PD1 (the UART) and PD2/PD3 as they are.
  PORTD = (PORTD & 0x0F) | (uint8_t)(ch << 4);
}

static uint16_t read_settled(uint8_t pin) {
  // The divider's source impedance (up to 150 kOhm) is far above the 10 kOhm the ADC's
  // sample-and-hold expects: the first conversion after a switch is thrown away.
  analogRead(pin);
  return (uint16_t)analogRead(pin);
}

static void scan(uint16_t *counts) {
  for (uint8_t ch = 0; ch < 16; ch++) {
    select_channel(ch);
    delayMicroseconds(SETTLE_US);
    counts[ch] = read_settled(A0);
    counts[16 + ch] = read_settled(A1);
  }
}

void setup() {
  DDRD |= 0xF0;  // D4..D7 outputs (mux select)
  // ADC prescaler 64: 250 kHz ADC clock, ~52 us per conversion, still 10-bit accurate.
  ADCSRA = (ADCSRA & ~0x07) | 0x06;
  Serial.begin(115200);  // 8N1; the Uno's U2X setting gives +2.1 % baud error
  frame[0] = 0xA5;
  frame[1] = 0x5A;
  frame[2] = PAYLOAD_LEN;
  next_scan_us = micros();
}

void loop() {
  // Wait for the slot; the signed difference handles the 71.6-minute micros() wrap.
  while ((int32_t)(micros() - next_scan_us) < 0) {
  }
  uint32_t now = micros();
  uint32_t t_us = now;
  // Late by more than a period (should not happen): skip the missed slots.
  while ((int32_t)(now - next_scan_us) >= (int32_t)PERIOD_US) {
    next_scan_us += PERIOD_US;
  }
  next_scan_us += PERIOD_US;

  uint16_t counts[N_CHANNELS];
  scan(counts);

  put_u32(frame + 3, seq);
  put_u32(frame + 7, t_us);
  for (uint8_t i = 0; i < N_CHANNELS; i++) {
    put_u16(frame + 11 + 2 * i, counts[i]);
  }
  put_u16(frame + 75, crc16(frame + 2, FRAME_LEN - 4));  // length byte + payload
  Serial.write(frame, FRAME_LEN);
  seq++;
}
