//! MAVLink 2 framing: CRC-16/MCRF4XX with the per-message `CRC_EXTRA`, packing (trailing
//! zero bytes of the payload truncated, as the protocol asks) and a byte-stream parser
//! that resynchronises after garbage. MAVLink 1 frames (`0xFE`) of known messages are
//! read too; only MAVLink 2 is written.

/// Start byte of a MAVLink 2 frame.
pub const STX_V2: u8 = 0xFD;
/// Start byte of a MAVLink 1 frame.
pub const STX_V1: u8 = 0xFE;
/// Largest MAVLink 2 frame: 10 header bytes, 255 payload, 2 CRC, 13 signature.
pub const MAX_FRAME_LEN: usize = 10 + 255 + 2 + 13;

/// CRC-16/MCRF4XX (the "X.25" CRC of MAVLink) accumulated over `bytes` from `crc`.
pub fn crc_accumulate(mut crc: u16, bytes: &[u8]) -> u16 {
    for &b in bytes {
        let mut tmp = b ^ (crc & 0xFF) as u8;
        tmp ^= tmp << 4;
        crc = (crc >> 8) ^ ((tmp as u16) << 8) ^ ((tmp as u16) << 3) ^ ((tmp as u16) >> 4);
    }
    crc
}

/// The frame CRC: over everything after the start byte up to the payload's end, then
/// the message's `CRC_EXTRA`.
pub fn frame_crc(header_and_payload: &[u8], crc_extra: u8) -> u16 {
    crc_accumulate(crc_accumulate(0xFFFF, header_and_payload), &[crc_extra])
}

/// `CRC_EXTRA` of the messages this crate knows (common dialect), by message id.
pub fn crc_extra(msg_id: u32) -> Option<u8> {
    Some(match msg_id {
        0 => 50,    // HEARTBEAT
        30 => 39,   // ATTITUDE
        32 => 185,  // LOCAL_POSITION_NED
        76 => 152,  // COMMAND_LONG
        77 => 143,  // COMMAND_ACK
        84 => 143,  // SET_POSITION_TARGET_LOCAL_NED
        102 => 158, // VISION_POSITION_ESTIMATE
        103 => 208, // VISION_SPEED_ESTIMATE
        105 => 93,  // HIGHRES_IMU
        111 => 34,  // TIMESYNC
        253 => 83,  // STATUSTEXT
        331 => 91,  // ODOMETRY
        _ => return None,
    })
}

/// Who sent a frame and its place in the sender's sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHeader {
    /// Sequence number (wraps at 256).
    pub seq: u8,
    /// Sender's system id.
    pub system_id: u8,
    /// Sender's component id.
    pub component_id: u8,
    /// Message id.
    pub msg_id: u32,
}

/// One message as a MAVLink 2 frame (`None` for a message id without a known
/// `CRC_EXTRA`).
pub fn encode(header: FrameHeader, msg: &crate::messages::Message) -> Option<Vec<u8>> {
    let extra = crc_extra(header.msg_id)?;
    let mut out = Vec::with_capacity(300);
    pack_v2(&mut out, header, extra, &msg.payload());
    Some(out)
}

/// Every message this crate decodes in `bytes` (a datagram or a stream chunk; garbage
/// and unknown ids skipped).
pub fn decode_all(bytes: &[u8]) -> Vec<(FrameHeader, crate::messages::Message)> {
    let mut parser = Parser::new();
    let mut out = Vec::new();
    parser.push_datagram(bytes, &mut |p| {
        if let Parsed::Frame(f) = p
            && let Some(m) = crate::messages::Message::decode(&f)
        {
            out.push((f.header, m));
        }
    });
    out
}

/// Appends one MAVLink 2 frame (unsigned) with `payload` to `out`. Trailing zero bytes
/// of the payload are not sent (at least one byte is).
pub fn pack_v2(out: &mut Vec<u8>, header: FrameHeader, crc_extra: u8, payload: &[u8]) {
    let mut len = payload.len().min(255);
    while len > 1 && payload[len - 1] == 0 {
        len -= 1;
    }
    let start = out.len();
    out.push(STX_V2);
    out.push(len as u8);
    out.push(0); // incompat flags: not signed
    out.push(0); // compat flags
    out.push(header.seq);
    out.push(header.system_id);
    out.push(header.component_id);
    out.extend_from_slice(&header.msg_id.to_le_bytes()[..3]);
    out.extend_from_slice(&payload[..len]);
    let crc = frame_crc(&out[start + 1..], crc_extra);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// One frame read off the link: its header and its payload, zero-extended to the full
/// length of the message when it was truncated.
#[derive(Debug, Clone, PartialEq)]
pub struct RawFrame {
    /// Header.
    pub header: FrameHeader,
    /// Payload bytes as received (zero-extended by the decoders).
    pub payload: Vec<u8>,
    /// Whether it came as MAVLink 1.
    pub v1: bool,
}

/// What the parser found in a chunk of bytes.
#[derive(Debug, Clone, PartialEq)]
pub enum Parsed {
    /// A frame of a known message with a valid CRC.
    Frame(RawFrame),
    /// A start byte with the header of a message this crate does not know (its CRC
    /// cannot be checked: a real frame or a false start; parsing goes on one byte later).
    Unknown(FrameHeader),
    /// A frame of a known message whose CRC did not match (dropped).
    BadCrc(FrameHeader),
}

/// Counts of what the parser skipped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ParseCounts {
    /// Bytes that were not the start of a frame.
    pub garbage_bytes: u64,
    /// Known frames with a wrong CRC.
    pub bad_crc: u64,
    /// Headers of unknown messages (real frames or false starts).
    pub unknown: u64,
    /// Good frames.
    pub frames: u64,
}

/// A MAVLink byte-stream parser: feed it bytes, take frames out. A datagram link feeds
/// each datagram whole; a frame cut at a datagram's end waits for the next bytes.
#[derive(Debug, Default)]
pub struct Parser {
    buf: Vec<u8>,
    counts: ParseCounts,
}

impl Parser {
    /// An empty parser.
    pub fn new() -> Self {
        Parser::default()
    }

    /// What was skipped and found so far.
    pub fn counts(&self) -> ParseCounts {
        self.counts
    }

    /// Adds bytes of a stream (a serial line) and calls `f` for everything complete
    /// found in them; a frame cut at the end waits for the next bytes.
    pub fn push(&mut self, bytes: &[u8], f: &mut dyn FnMut(Parsed)) {
        self.parse(bytes, false, f);
    }

    /// Parses one whole datagram: nothing of it waits for more bytes (a start byte too
    /// close to the end is garbage, and the rest is still searched).
    pub fn push_datagram(&mut self, bytes: &[u8], f: &mut dyn FnMut(Parsed)) {
        self.parse(bytes, true, f);
        self.buf.clear();
    }

    fn parse(&mut self, bytes: &[u8], complete: bool, f: &mut dyn FnMut(Parsed)) {
        self.buf.extend_from_slice(bytes);
        let mut pos = 0;
        while pos < self.buf.len() {
            let b = self.buf[pos];
            if b != STX_V2 && b != STX_V1 {
                self.counts.garbage_bytes += 1;
                pos += 1;
                continue;
            }
            match self.try_frame(pos) {
                Step::NeedMore if !complete => break,
                Step::NeedMore | Step::Skip => {
                    self.counts.garbage_bytes += 1;
                    pos += 1;
                }
                Step::Done(len, parsed) => {
                    match &parsed {
                        Parsed::Frame(_) => self.counts.frames += 1,
                        Parsed::Unknown(_) => self.counts.unknown += 1,
                        Parsed::BadCrc(_) => self.counts.bad_crc += 1,
                    }
                    // A bad CRC may mean a false start byte, and an unknown message's CRC
                    // cannot be checked, so its length is not trusted either: both
                    // resynchronise one byte on (a real unknown frame's bytes are then
                    // searched too; a false frame needs a matching CRC, 2⁻¹⁶).
                    pos += if matches!(parsed, Parsed::Frame(_)) {
                        len
                    } else {
                        1
                    };
                    f(parsed);
                }
            }
        }
        self.buf.drain(..pos);
        // A stuck partial frame never grows past one frame.
        if self.buf.len() > MAX_FRAME_LEN {
            let cut = self.buf.len() - MAX_FRAME_LEN;
            self.counts.garbage_bytes += cut as u64;
            self.buf.drain(..cut);
        }
    }

    fn try_frame(&self, pos: usize) -> Step {
        let b = &self.buf[pos..];
        let v1 = b[0] == STX_V1;
        let header_len = if v1 { 6 } else { 10 };
        if b.len() < 2 {
            return Step::NeedMore;
        }
        let len = b[1] as usize;
        if b.len() < header_len {
            return Step::NeedMore;
        }
        let signed = !v1 && b[2] & 0x01 != 0;
        if !v1 && b[2] & !0x01 != 0 {
            return Step::Skip; // unknown incompatibility flags
        }
        let total = header_len + len + 2 + if signed { 13 } else { 0 };
        if b.len() < total {
            return Step::NeedMore;
        }
        let header = if v1 {
            FrameHeader {
                seq: b[2],
                system_id: b[3],
                component_id: b[4],
                msg_id: b[5] as u32,
            }
        } else {
            FrameHeader {
                seq: b[4],
                system_id: b[5],
                component_id: b[6],
                msg_id: u32::from_le_bytes([b[7], b[8], b[9], 0]),
            }
        };
        let Some(extra) = crc_extra(header.msg_id) else {
            return Step::Done(total, Parsed::Unknown(header));
        };
        let crc = frame_crc(&b[1..header_len + len], extra);
        let got = u16::from_le_bytes([b[header_len + len], b[header_len + len + 1]]);
        if crc != got {
            return Step::Done(total, Parsed::BadCrc(header));
        }
        Step::Done(
            total,
            Parsed::Frame(RawFrame {
                header,
                payload: b[header_len..header_len + len].to_vec(),
                v1,
            }),
        )
    }
}

enum Step {
    NeedMore,
    Skip,
    Done(usize, Parsed),
}
