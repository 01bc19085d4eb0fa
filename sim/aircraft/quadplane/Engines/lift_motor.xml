<?xml version="1.0"?>
<!-- Lift motor: 6S outrunner of the 360 rpm/V class (quadplane lift-motor size). -->
<brushless_dc_motor name="quadplane lift motor">
  <velocityconstant> 360 </velocityconstant>
  <coilresistance> 0.12 </coilresistance>
  <noloadcurrent> 0.5 </noloadcurrent>
  <maxvolts> 22.2 </maxvolts>
</brushless_dc_motor>
