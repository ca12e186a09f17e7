//! Integration, end-to-end and official-LCM conformance tests.
