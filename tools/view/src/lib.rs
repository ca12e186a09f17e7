//! `hsc-view`: the participant's screen and the experimenter's live view (work in progress).
