<?xml version="1.0"?>
<!-- Pusher motor: 6S outrunner of the 450 rpm/V class. -->
<brushless_dc_motor name="quadplane pusher motor">
  <velocityconstant> 450 </velocityconstant>
  <coilresistance> 0.12 </coilresistance>
  <noloadcurrent> 0.5 </noloadcurrent>
  <maxvolts> 22.2 </maxvolts>
</brushless_dc_motor>
