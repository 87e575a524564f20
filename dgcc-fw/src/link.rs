//! The link between the UAVs' filters, through dgcc-core's wire format
//! (`dgcc_core::wire`: postcard payload, CRC-32, COBS, unsigned frames):
//! each sender encodes its message into its frame buffer, each receiver
//! decodes (and checks) the frames of the others with its own
//! `wire::Receiver`, which keeps the per-sender epoch table.

use dgcc_core::Message;
use dgcc_core::wire::{self, Auth, EncodeError, WireError};

/// Largest frame of the sweep: `f32`, L = 4 (N = 24), unsigned.
pub const FRAME_MAX: usize = wire::max_frame_len(4, 24, Auth::None);

/// Why a frame was not sent or not received.
#[derive(Debug, Clone, Copy)]
pub enum LinkError {
    Encode(EncodeError),
    Wire(WireError),
}

/// One sender's frame buffer: the bytes on the air.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    len: usize,
    bytes: [u8; FRAME_MAX],
}

impl Frame {
    pub const EMPTY: Self = Frame {
        len: 0,
        bytes: [0; FRAME_MAX],
    };

    /// Encodes `m` into the buffer (COBS frame, delimiter included).
    #[inline(never)]
    pub fn encode<const N: usize>(&mut self, m: &Message<f32, N>) -> Result<(), LinkError> {
        self.len = 0;
        self.len = wire::encode(m, &mut self.bytes).map_err(LinkError::Encode)?;
        Ok(())
    }

    /// Nothing sent this epoch.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Frame length in bytes (0: nothing sent).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Decodes and checks the frame at receiver `rx`.
    #[inline(never)]
    pub fn decode<const L: usize, const N: usize>(
        &self,
        rx: &mut wire::Receiver<L>,
    ) -> Result<Message<f32, N>, LinkError> {
        // `receive_into` a message built in place in the result: no copy
        // of the 1380-byte message through `map_err`.
        let mut r = Ok(wire::blank());
        if let Ok(m) = &mut r
            && let Err(e) = rx.receive_into::<f32, N>(&self.bytes[..self.len], m)
        {
            r = Err(LinkError::Wire(e));
        }
        r
    }
}
