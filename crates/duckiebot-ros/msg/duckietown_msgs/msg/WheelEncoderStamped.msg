Header header
uint8 ENCODER_TYPE_ABSOLUTE=0
uint8 ENCODER_TYPE_INCREMENTAL=1
int32 data
uint16 resolution
uint8 type
