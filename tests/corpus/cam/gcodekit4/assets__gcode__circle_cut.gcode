; Circle cut test for laser cutter
; 30mm diameter circle centered at X20 Y20
; Laser intensity S255
; Path repeated 20 times

G21 ; Units in millimeters
G90 ; Absolute coordinates
G0 X35 Y20 ; Move to start point (right side of circle)
M3 S255 ; Laser on at full intensity

; Circle 1
G2 X35 Y20 I-15 J0

; Circle 2
G2 X35 Y20 I-15 J0

; Circle 3
G2 X35 Y20 I-15 J0

; Circle 4
G2 X35 Y20 I-15 J0

; Circle 5
G2 X35 Y20 I-15 J0

; Circle 6
G2 X35 Y20 I-15 J0

; Circle 7
G2 X35 Y20 I-15 J0

; Circle 8
G2 X35 Y20 I-15 J0

; Circle 9
G2 X35 Y20 I-15 J0

; Circle 10
G2 X35 Y20 I-15 J0

; Circle 11
G2 X35 Y20 I-15 J0

; Circle 12
G2 X35 Y20 I-15 J0

; Circle 13
G2 X35 Y20 I-15 J0

; Circle 14
G2 X35 Y20 I-15 J0

; Circle 15
G2 X35 Y20 I-15 J0

; Circle 16
G2 X35 Y20 I-15 J0

; Circle 17
G2 X35 Y20 I-15 J0

; Circle 18
G2 X35 Y20 I-15 J0

; Circle 19
G2 X35 Y20 I-15 J0

; Circle 20
G2 X35 Y20 I-15 J0

M5 ; Laser off